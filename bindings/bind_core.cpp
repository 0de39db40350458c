// Exceptions: the C++ tree rooted at servoloop::Error maps to servoloop._core.Error and subclasses.
#include <pybind11/pybind11.h>

#include "bind.hpp"
#include "servoloop/core/error.hpp"

namespace py = pybind11;

namespace servoloop::bindings {

void bind_core(py::module_& m) {
  static py::exception<Error> error(m, "Error", PyExc_RuntimeError);
  static py::exception<ConfigError> config_error(m, "ConfigError", error.ptr());
  static py::exception<CanError> can_error(m, "CanError", error.ptr());
  static py::exception<ProtocolError> protocol_error(m, "ProtocolError", error.ptr());
  static py::exception<TimeoutError> timeout_error(m, "TimeoutError", error.ptr());
  static py::exception<RealtimeError> realtime_error(m, "RealtimeError", error.ptr());
  py::register_exception_translator([](std::exception_ptr p) {
    // Most-derived first: pybind11 tries translators in reverse registration order.
    try {
      if (p) std::rethrow_exception(p);
    } catch (const ConfigError& e) {
      config_error(e.what());
    } catch (const CanError& e) {
      can_error(e.what());
    } catch (const ProtocolError& e) {
      protocol_error(e.what());
    } catch (const TimeoutError& e) {
      timeout_error(e.what());
    } catch (const RealtimeError& e) {
      realtime_error(e.what());
    } catch (const Error& e) {
      error(e.what());
    }
  });
  m.attr("__version__") = SERVOLOOP_VERSION;
}

}  // namespace servoloop::bindings
