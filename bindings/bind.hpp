#pragma once
#include <pybind11/pybind11.h>

namespace servoloop::bindings {
void bind_core(pybind11::module_& m);     // exception tree, version
void bind_can(pybind11::module_& m);      // Frame, SocketCanBus, VirtualBus
void bind_drivers(pybind11::module_& m);  // MIT codec
void bind_control(pybind11::module_& m);  // Pid
void bind_daemon(pybind11::module_& m);   // config loader/validator
void bind_lti(pybind11::module_& m);      // state space, analysis, design, observers
void bind_trajectory(pybind11::module_& m);  // filters, limiters, trajectories, feedforward
void bind_dynamics(pybind11::module_& m);  // rigid-body models, RNEA/CRBA/ABA, computed torque
}  // namespace servoloop::bindings
