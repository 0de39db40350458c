// servoloop._core control bindings: PidParams, Pid and the option enums, named as in C++
// (tests/data/api_names.toml). Python's servoloop.control.Pid subclasses _core.Pid to parse
// keyword options (scalars or per-axis arrays); update() runs straight into C++ here, numpy in
// and out.
#include <pybind11/eigen.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <optional>
#include <string>

#include "bind.hpp"
#include "servoloop/control/pid.hpp"

namespace py = pybind11;

namespace servoloop::bindings {
namespace {

using control::AntiWindup;
using control::DerivativeMode;
using control::Pid;
using control::PidCompat;
using control::PidParams;
using Vector = Eigen::VectorXd;
using VectorIn = Eigen::Ref<const Eigen::VectorXd>;

bool needs_velocity(const Pid& pid) {
  for (const auto mode : pid.params().derivative) {
    if (mode == DerivativeMode::kMeasured) return true;
  }
  return false;
}

void check_velocity(const Pid& pid, bool given) {
  if (needs_velocity(pid) && !given) {
    throw ArgumentError("update(): velocity= is required: some axes use derivative='measured'");
  }
  if (!needs_velocity(pid) && given) {
    throw ArgumentError("update(): velocity= is only used with derivative='measured'");
  }
}

void check_size(const Pid& pid, const char* name, Eigen::Index size) {
  if (size != pid.size()) {
    throw ArgumentError("update(): " + std::string(name) + " has " + std::to_string(size) +
                        " entries, this Pid has " + std::to_string(pid.size()) + " axes");
  }
}

double update_scalar(Pid& pid, double r, double y, double feedforward,
                     std::optional<double> velocity) {
  if (pid.size() != 1) {
    throw ArgumentError("update(): this Pid has " + std::to_string(pid.size()) +
                        " axes; pass arrays of that length");
  }
  check_velocity(pid, velocity.has_value());
  return velocity ? pid.update(r, y, feedforward, *velocity) : pid.update(r, y, feedforward);
}

Vector update_vector(Pid& pid, const VectorIn& r, const VectorIn& y,
                     const std::optional<VectorIn>& feedforward,
                     const std::optional<VectorIn>& velocity) {
  check_size(pid, "r", r.size());
  check_size(pid, "y", y.size());
  if (feedforward) check_size(pid, "feedforward", feedforward->size());
  if (velocity) check_size(pid, "velocity", velocity->size());
  check_velocity(pid, velocity.has_value());
  if (velocity) {
    return pid.update(r, y, feedforward ? *feedforward : VectorIn(Vector::Zero(pid.size())),
                      *velocity);
  }
  return feedforward ? pid.update(r, y, *feedforward) : pid.update(r, y);
}

void bind_enums(py::module_& m) {
  py::enum_<DerivativeMode>(m, "DerivativeMode", "Where the PID's D term comes from")
      .value("filtered", DerivativeMode::kFiltered)
      .value("moving_average", DerivativeMode::kMovingAverage)
      .value("measured", DerivativeMode::kMeasured);
  py::enum_<AntiWindup>(m, "AntiWindup", "How the PID's integrator is kept from winding up")
      .value("none", AntiWindup::kNone)
      .value("clamp", AntiWindup::kClamp)
      .value("back_calculation", AntiWindup::kBackCalculation);
  py::enum_<PidCompat>(m, "PidCompat", "Arithmetic the PID reproduces")
      .value("none", PidCompat::kNone)
      .value("simple_pid", PidCompat::kSimplePid);
  m.def("parse_derivative_mode", &control::parse_derivative_mode, py::arg("name"));
  m.def("parse_anti_windup", &control::parse_anti_windup, py::arg("name"));
  m.def("parse_pid_compat", &control::parse_pid_compat, py::arg("name"));
}

void bind_params(py::module_& m) {
  py::class_<PidParams>(m, "PidParams", "Parameters of a Pid, one entry per axis (C++ PidParams)")
      .def(py::init<>())
      .def_static("parallel",
                  py::overload_cast<double, const Vector&, const Vector&, const Vector&>(
                      &PidParams::parallel),
                  py::arg("dt_s"), py::arg("kp"), py::arg("ki"), py::arg("kd"))
      .def_readwrite("dt_s", &PidParams::dt_s)
      .def_readwrite("kp", &PidParams::kp)
      .def_readwrite("ki", &PidParams::ki)
      .def_readwrite("kd", &PidParams::kd)
      .def_readwrite("b", &PidParams::b)
      .def_readwrite("c", &PidParams::c)
      .def_readwrite("tf_s", &PidParams::tf_s)
      .def_readwrite("n_filter", &PidParams::n_filter)
      .def_readwrite("derivative", &PidParams::derivative)
      .def_readwrite("derivative_window", &PidParams::derivative_window)
      .def_readwrite("anti_windup", &PidParams::anti_windup)
      .def_readwrite("tt_s", &PidParams::tt_s)
      .def_readwrite("integral_min", &PidParams::integral_min)
      .def_readwrite("integral_max", &PidParams::integral_max)
      .def_readwrite("output_min", &PidParams::output_min)
      .def_readwrite("output_max", &PidParams::output_max)
      .def_readwrite("output_rate_limit", &PidParams::output_rate_limit)
      .def_readwrite("deadband", &PidParams::deadband)
      .def_readwrite("wrap", &PidParams::wrap)
      .def_readwrite("compat", &PidParams::compat)
      .def_property_readonly("size", &PidParams::size)
      .def("validate", &PidParams::validate);
}

void bind_pid(py::module_& m) {
  py::class_<Pid> pid(m, "Pid", "Discrete PID over n axes (C++ servoloop::control::Pid)");
  pid.def(py::init<PidParams>(), py::arg("params"))
      .def("update", &update_scalar, py::arg("r"), py::arg("y"), py::arg("feedforward") = 0.0,
           py::arg("velocity") = py::none(),
           "One step of a 1-axis Pid: setpoint r, measurement y -> command (float)")
      .def("update", &update_vector, py::arg("r"), py::arg("y"),
           py::arg("feedforward") = py::none(), py::arg("velocity") = py::none(),
           "One step for n axes: arrays of length n in, array of commands out")
      .def("reset", &Pid::reset, "Forget integrator, filters, previous samples and the fault")
      .def_property_readonly("fault", &Pid::fault,
                             "True once an input was NaN/inf (output held), until reset()")
      .def(
          "set_manual",
          [](Pid& pid, const VectorIn& u) {
            if (!pid.set_manual(u)) {
              throw ArgumentError("set_manual(): u needs " + std::to_string(pid.size()) +
                                  " finite values");
            }
          },
          py::arg("u"), "Manual mode with output u; set_auto() resumes without a step")
      .def("set_auto", &Pid::set_auto, "Back to automatic mode (bumpless)")
      .def_property_readonly("manual", &Pid::manual, "True in manual mode")
      .def(
          "set_gains",
          [](Pid& pid, const VectorIn& kp, const VectorIn& ki, const VectorIn& kd) {
            if (!pid.set_gains(kp, ki, kd)) {
              throw ArgumentError(
                  "set_gains(): kp, ki, kd need " + std::to_string(pid.size()) +
                  " finite values each (and kp != 0 where n_filter sets the derivative filter)");
            }
          },
          py::arg("kp"), py::arg("ki"), py::arg("kd"), "New parallel gains, bumpless")
      .def_property_readonly("size", &Pid::size, "Number of axes")
      .def_property_readonly("dt_s", &Pid::dt_s, "Sample period [s]")
      // A copy: a reference would let Python resize vectors under the running controller.
      .def_property_readonly("params", [](const Pid& p) -> PidParams { return p.params(); },
                             "The PidParams in use (a copy)")
      .def_property_readonly("kp", [](const Pid& p) -> Vector { return p.params().kp; },
                             "Proportional gain per axis in use [u/y]")
      .def_property_readonly("ki", [](const Pid& p) -> Vector { return p.params().ki; },
                             "Integral gain per axis in use [u/(y s)]")
      .def_property_readonly("kd", [](const Pid& p) -> Vector { return p.params().kd; },
                             "Derivative gain per axis in use [u s/y]")
      .def_property_readonly("tf_s", [](const Pid& p) -> Vector { return p.tf_s(); },
                             "Derivative filter time constant in use [s]")
      .def_property_readonly("tt_s", [](const Pid& p) -> Vector { return p.tt_s(); },
                             "Tracking time in use [s] (inf: nothing to track)")
      .def_property_readonly("output", [](const Pid& p) -> Vector { return p.output(); },
                             "Last command per axis [u]")
      .def_property_readonly("proportional", [](const Pid& p) -> Vector { return p.proportional(); },
                             "Last P term per axis [u]")
      .def_property_readonly("integral", [](const Pid& p) -> Vector { return p.integral(); },
                             "Integrator per axis [u], already advanced for the next sample")
      .def_property_readonly("derivative", [](const Pid& p) -> Vector { return p.derivative(); },
                             "Last D term per axis [u]");
  // The names of servoloop 0.1.0, before the C++ spelling was adopted.
  def_deprecated_alias(pid, "n", "size");
  def_deprecated_alias(pid, "dt", "dt_s");
  def_deprecated_alias(pid, "tf", "tf_s");
  def_deprecated_alias(pid, "tt", "tt_s");
}

}  // namespace

void bind_control(py::module_& m) {
  bind_enums(m);
  bind_params(m);
  bind_pid(m);
}

}  // namespace servoloop::bindings
