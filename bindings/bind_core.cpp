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
    // Most-derived first. PyErr_SetString works with every pybind11 from 2.10 to 3.x.
    try {
      if (p) std::rethrow_exception(p);
    } catch (const ConfigError& e) {
      PyErr_SetString(config_error.ptr(), e.what());
    } catch (const CanError& e) {
      PyErr_SetString(can_error.ptr(), e.what());
    } catch (const ProtocolError& e) {
      PyErr_SetString(protocol_error.ptr(), e.what());
    } catch (const TimeoutError& e) {
      PyErr_SetString(timeout_error.ptr(), e.what());
    } catch (const RealtimeError& e) {
      PyErr_SetString(realtime_error.ptr(), e.what());
    } catch (const Error& e) {
      PyErr_SetString(error.ptr(), e.what());
    }
  });
  m.attr("__version__") = SERVOLOOP_VERSION;
}

}  // namespace servoloop::bindings
