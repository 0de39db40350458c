// servoloop._core: the compiled half of the Python package. Each area binds itself.
#include <pybind11/pybind11.h>

#include "bind.hpp"

PYBIND11_MODULE(_core, m) {
  m.doc() = "servoloop C++ core (CAN, drivers, control, daemon config)";
  servoloop::bindings::bind_core(m);
  servoloop::bindings::bind_can(m);
  servoloop::bindings::bind_drivers(m);
  servoloop::bindings::bind_control(m);
  servoloop::bindings::bind_lti(m);
  servoloop::bindings::bind_trajectory(m);
  servoloop::bindings::bind_dynamics(m);
  servoloop::bindings::bind_daemon(m);  // last: its config classes hold the types bound above
}
