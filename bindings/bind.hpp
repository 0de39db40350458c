#pragma once
#include <pybind11/pybind11.h>

#include <stdexcept>
#include <string>

namespace servoloop::bindings {
void bind_core(pybind11::module_& m);     // exception tree, version
void bind_can(pybind11::module_& m);      // Frame, SocketCanBus, VirtualBus
void bind_drivers(pybind11::module_& m);  // MIT codec
void bind_control(pybind11::module_& m);  // Pid
void bind_daemon(pybind11::module_& m);   // config loader/validator
void bind_lti(pybind11::module_& m);      // state space, analysis, design, observers
void bind_trajectory(pybind11::module_& m);  // filters, limiters, trajectories, feedforward
void bind_dynamics(pybind11::module_& m);  // rigid-body models, RNEA/CRBA/ABA, computed torque

/// A Python argument the binding rejects (wrong size, out of range). It exists only at the
/// boundary: C++ callers get a fault flag or ConfigError instead. bind_core translates it to
/// servoloop.ArgumentError, a servoloop.Error that is also a ValueError (so `except ValueError`
/// written before it existed keeps working).
class ArgumentError : public std::invalid_argument {
 public:
  using std::invalid_argument::invalid_argument;
};

/// Binds `old_name` as a read-only property that warns (DeprecationWarning) and returns the
/// attribute `new_name`: a renamed attribute keeps working for code written against the old name.
template <class Class>
void def_deprecated_alias(Class& cls, const char* old_name, const char* new_name) {
  std::string message = old_name;
  message += " is deprecated: use ";
  message += new_name;
  cls.def_property_readonly(
      old_name,
      [message, new_name](const pybind11::object& self) {
        if (PyErr_WarnEx(PyExc_DeprecationWarning, message.c_str(), 1) != 0) {
          throw pybind11::error_already_set();  // warnings configured as errors
        }
        return self.attr(new_name);
      },
      ("Deprecated alias of " + std::string(new_name)).c_str());
}

/// Warns (DeprecationWarning) with `message`: the overload kept for a keyword's old spelling
/// (`dt=` where C++ says dt_s) calls it, then does what the current overload does.
inline void warn_deprecated(const char* message) {
  if (PyErr_WarnEx(PyExc_DeprecationWarning, message, 1) != 0) {
    throw pybind11::error_already_set();  // warnings configured as errors
  }
}
}  // namespace servoloop::bindings
