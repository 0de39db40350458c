// Exceptions: the C++ tree rooted at servoloop::Error maps to servoloop._core.Error and subclasses;
// every exception the package raises for its own reasons is one of them (docs/python_api.md).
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
  // Also a ValueError: Python code that caught the ValueError these arguments used to raise still
  // catches them.
  static py::exception<ArgumentError> argument_error(m, "ArgumentError",
                                                     py::make_tuple(error, py::handle(PyExc_ValueError)));
  error.doc() = "Root of every exception servoloop raises (C++ servoloop::Error)";
  config_error.doc() = "Invalid configuration or parameters; the message names the key and what is accepted";
  can_error.doc() = "A CAN socket or bus operation failed";
  protocol_error.doc() = "A drive protocol was violated";
  timeout_error.doc() = "A bounded wait ran out (servoloop's, not the builtin TimeoutError)";
  realtime_error.doc() = "Real-time setup (clock, thread) failed";
  argument_error.doc() = "A Python argument was rejected (wrong size, out of range); also a ValueError";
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
    } catch (const ArgumentError& e) {
      PyErr_SetString(argument_error.ptr(), e.what());
    }
  });
  m.attr("__version__") = SERVOLOOP_VERSION;
}

}  // namespace servoloop::bindings
