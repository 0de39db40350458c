// Filters, limiters, trajectory generators and feedforward of servoloop::control, bound into
// the submodule servoloop._core.trajectory (python/servoloop/trajectory.py re-exports it).
// Thin: same names as C++, numpy in and out; array overloads of update()/sample() run the
// C++ loop over every element.
#include <pybind11/complex.h>
#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <string>
#include <vector>

#include "servoloop/control/biquad.hpp"
#include "servoloop/control/cubic_spline_trajectory.hpp"
#include "servoloop/control/feedforward.hpp"
#include "servoloop/control/first_order_low_pass.hpp"
#include "servoloop/control/jerk_limited_filter.hpp"
#include "servoloop/control/jerk_profile.hpp"
#include "servoloop/control/limiters.hpp"
#include "servoloop/control/minimum_jerk_trajectory.hpp"
#include "servoloop/control/moving_average.hpp"
#include "servoloop/control/scurve_trajectory.hpp"
#include "servoloop/control/trapezoidal_trajectory.hpp"
#include "bind.hpp"
#include "servoloop/core/error.hpp"

namespace py = pybind11;
using namespace py::literals;


namespace {

using namespace servoloop::control;
using servoloop::bindings::ArgumentError;
using servoloop::bindings::def_deprecated_alias;
using servoloop::bindings::warn_deprecated;
using Array = py::array_t<double, py::array::c_style | py::array::forcecast>;
constexpr double kInf = std::numeric_limits<double>::infinity();

// f applied to every element of x, same shape out.
template <typename F>
Array map_array(const Array& x, F&& f) {
  Array out(std::vector<py::ssize_t>(x.shape(), x.shape() + x.ndim()));
  const double* in = x.data();
  double* o = out.mutable_data();
  for (py::ssize_t i = 0; i < x.size(); ++i) o[i] = f(in[i]);
  return out;
}

py::array_t<double> sample_rows(const TrajectorySample* begin, std::size_t n,
                                 std::vector<py::ssize_t> shape) {
  shape.push_back(4);
  py::array_t<double> out(shape);
  double* o = out.mutable_data();
  for (std::size_t i = 0; i < n; ++i) {
    o[4 * i] = begin[i].position;
    o[4 * i + 1] = begin[i].velocity;
    o[4 * i + 2] = begin[i].acceleration;
    o[4 * i + 3] = begin[i].jerk;
  }
  return out;
}

// Trajectory.sample over an array of times: shape t.shape + (4,), columns p, v, a, j.
py::array_t<double> sample_many(const Trajectory& tr, const Array& t) {
  std::vector<TrajectorySample> s(static_cast<std::size_t>(t.size()));
  for (py::ssize_t i = 0; i < t.size(); ++i) s[static_cast<std::size_t>(i)] = tr.sample(t.data()[i]);
  return sample_rows(s.data(), s.size(), std::vector<py::ssize_t>(t.shape(), t.shape() + t.ndim()));
}

std::vector<double> to_vector(const Array& x, const char* what) {
  if (x.ndim() != 1) throw ArgumentError(std::string(what) + " must be a 1-D array");
  return {x.data(), x.data() + x.size()};
}

Eigen::VectorXd to_eigen(const Array& x, const char* what) {
  const std::vector<double> v = to_vector(x, what);
  return Eigen::Map<const Eigen::VectorXd>(v.data(), static_cast<Eigen::Index>(v.size()));
}

// A per-joint value: a number (0-d) broadcast to n joints, or a 1-D array of n entries.
Eigen::VectorXd per_joint(const Array& x, py::ssize_t n, const char* what) {
  if (x.ndim() == 0) return Eigen::VectorXd::Constant(n, x.data()[0]);
  Eigen::VectorXd v = to_eigen(x, what);
  if (v.size() != n) {
    std::string message = what;
    message += " has " + std::to_string(v.size()) + " entries, another coefficient has ";
    message += std::to_string(n);
    throw ArgumentError(message);
  }
  return v;
}

// (b, a) in scipy's convention from a first-order or biquad section.
py::tuple first_order_ba(const FirstOrderLowPass& f) {
  const auto c = f.coefficients();
  return py::make_tuple(py::array_t<double>(2, std::array<double, 2>{c[0], c[1]}.data()),
                        py::array_t<double>(2, std::array<double, 2>{1.0, c[2]}.data()));
}

py::tuple biquad_ba(const Biquad& f) {
  const auto& c = f.coefficients();
  return py::make_tuple(py::array_t<double>(3, std::array<double, 3>{c.b0, c.b1, c.b2}.data()),
                        py::array_t<double>(3, std::array<double, 3>{1.0, c.a1, c.a2}.data()));
}

BiquadCoefficients biquad_from_ba(const Array& b, const Array& a) {
  const auto bv = to_vector(b, "b"), av = to_vector(a, "a");
  if (bv.size() != 3 || av.size() != 3) throw ArgumentError("b and a must have 3 entries each");
  if (av[0] == 0.0 || !std::isfinite(av[0])) throw ArgumentError("a[0] must be finite and nonzero");
  return {bv[0] / av[0], bv[1] / av[0], bv[2] / av[0], av[1] / av[0], av[2] / av[0]};
}

template <typename T>
py::array_t<std::complex<double>> complex_pair(const T& z) {
  return py::array_t<std::complex<double>>(2, z.data());
}

// A SISO block with update(x) -> y: bind the scalar and the array form.
template <typename Class, typename PyClass>
void bind_update(PyClass& cls, const char* doc) {
  cls.def("update", [](Class& self, double x) { return self.update(x); }, "x"_a, doc);
  cls.def(
      "update", [](Class& self, const Array& x) {
        return map_array(x, [&](double v) { return self.update(v); });
      },
      "x"_a, "update() applied to each element in order; same shape out");
}

std::string repr_limits(const MotionLimits& l) {
  std::ostringstream os;
  os.precision(17);
  os << "MotionLimits(max_velocity=" << l.max_velocity << ", max_acceleration="
     << l.max_acceleration << ", max_jerk=" << l.max_jerk << ")";
  return os.str();
}

void bind_values(py::module_& m) {
  py::class_<MotionLimits>(m, "MotionLimits", "Symmetric |v|, |a|, |j| limits [u/s, u/s^2, u/s^3]")
      .def(py::init([](double v, double a, double j) { return MotionLimits{v, a, j}; }),
           "max_velocity"_a, "max_acceleration"_a, "max_jerk"_a = kInf)
      .def_readwrite("max_velocity", &MotionLimits::max_velocity)
      .def_readwrite("max_acceleration", &MotionLimits::max_acceleration)
      .def_readwrite("max_jerk", &MotionLimits::max_jerk)
      .def("__repr__", &repr_limits);

  py::class_<MotionState>(m, "MotionState", "Position [u], velocity [u/s], acceleration [u/s^2]")
      .def(py::init([](double p, double v, double a) { return MotionState{p, v, a}; }),
           "position"_a = 0.0, "velocity"_a = 0.0, "acceleration"_a = 0.0)
      .def_readwrite("position", &MotionState::position)
      .def_readwrite("velocity", &MotionState::velocity)
      .def_readwrite("acceleration", &MotionState::acceleration)
      .def("__repr__", [](const MotionState& s) {
        return "MotionState(position=" + std::to_string(s.position) + ", velocity=" +
               std::to_string(s.velocity) + ", acceleration=" + std::to_string(s.acceleration) + ")";
      });

  py::class_<TrajectorySample>(m, "TrajectorySample",
                               "Position [u], velocity [u/s], acceleration [u/s^2], jerk [u/s^3]")
      .def_readonly("position", &TrajectorySample::position)
      .def_readonly("velocity", &TrajectorySample::velocity)
      .def_readonly("acceleration", &TrajectorySample::acceleration)
      .def_readonly("jerk", &TrajectorySample::jerk)
      .def("__iter__", [](const TrajectorySample& s) {
        return py::iter(py::make_tuple(s.position, s.velocity, s.acceleration, s.jerk));
      })
      .def("__repr__", [](const TrajectorySample& s) {
        return "TrajectorySample(position=" + std::to_string(s.position) + ", velocity=" +
               std::to_string(s.velocity) + ", acceleration=" + std::to_string(s.acceleration) +
               ", jerk=" + std::to_string(s.jerk) + ")";
      });
}

void bind_trajectories(py::module_& m) {
  py::class_<Trajectory>(m, "Trajectory", "A one-axis setpoint generator on [0, duration]")
      .def_property_readonly("duration", &Trajectory::duration, "Length of the motion [s]")
      .def("sample", &Trajectory::sample, "t"_a, "Position, velocity, acceleration, jerk at t [s]")
      .def("sample", &sample_many, "t"_a,
           "Samples at an array of times: shape t.shape + (4,), columns p, v, a, j");

  py::class_<JerkProfile, Trajectory>(m, "JerkProfile", "Piecewise-constant-jerk motion")
      .def_property_readonly("start", &JerkProfile::start)
      .def_property_readonly("end", &JerkProfile::end)
      .def_property_readonly("segments", [](const JerkProfile& p) {
        py::list out;
        for (std::size_t i = 0; i < p.size(); ++i) {
          const auto& s = p.segment(i);
          out.append(py::make_tuple(s.start_s, s.duration_s, s.jerk));
        }
        return out;
      }, "(start_s, duration_s, jerk) of each segment");

  py::class_<SCurveTrajectory, Trajectory>(m, "SCurveTrajectory",
                                           "Time-optimal jerk-limited rest-to-rest S-curve")
      .def(py::init<double, double, const MotionLimits&>(), "start_position"_a, "end_position"_a,
           "limits"_a)
      .def_property_readonly("peak_velocity", &SCurveTrajectory::peak_velocity)
      .def_property_readonly("phase_durations", [](const SCurveTrajectory& s) {
        const auto d = s.phase_durations();
        return py::array_t<double>(7, d.data());
      }, "Durations of the 7 phases [s]")
      .def_property_readonly("limits", &SCurveTrajectory::limits)
      .def_property_readonly("profile", &SCurveTrajectory::profile);

  py::class_<TrapezoidalTrajectory, Trajectory>(m, "TrapezoidalTrajectory",
                                                "Time-optimal rest-to-rest trapezoidal velocity")
      .def(py::init<double, double, double, double>(), "start_position"_a, "end_position"_a,
           "max_velocity"_a, "max_acceleration"_a)
      .def_property_readonly("peak_velocity", &TrapezoidalTrajectory::peak_velocity)
      .def_property_readonly("acceleration_time", &TrapezoidalTrajectory::acceleration_time)
      .def_property_readonly("cruise_time", &TrapezoidalTrajectory::cruise_time)
      .def_property_readonly("triangular", &TrapezoidalTrajectory::triangular);

  py::class_<MinimumJerkTrajectory, Trajectory>(m, "MinimumJerkTrajectory",
                                                "Quintic between two boundary states")
      .def(py::init<const MotionState&, const MotionState&, double>(), "start"_a, "end"_a,
           "duration"_a)
      .def_static("from_limits", &MinimumJerkTrajectory::from_limits, "start_position"_a,
                  "end_position"_a, "limits"_a,
                  "Rest to rest in the shortest duration within the limits")
      .def_property_readonly("coefficients", [](const MinimumJerkTrajectory& t) {
        return py::array_t<double>(6, t.coefficients().data());
      }, "c0..c5 of p(t) = sum c_k t^k");

  py::class_<CubicSplineTrajectory, Trajectory>(m, "CubicSplineTrajectory",
                                                "Clamped cubic spline through waypoints")
      .def(py::init([](const Array& t, const Array& p, double v0, double vn) {
             const auto tv = to_vector(t, "times"), pv = to_vector(p, "positions");
             return CubicSplineTrajectory(tv, pv, v0, vn);
           }),
           "times"_a, "positions"_a, "start_velocity"_a = 0.0, "end_velocity"_a = 0.0)
      .def_property_readonly("knots", [](const CubicSplineTrajectory& s) {
        return py::array_t<double>(static_cast<py::ssize_t>(s.knots().size()), s.knots().data());
      })
      .def_property_readonly("knot_velocities", [](const CubicSplineTrajectory& s) {
        const auto& v = s.knot_velocities();
        return py::array_t<double>(static_cast<py::ssize_t>(v.size()), v.data());
      });

  // The C++ functions take valid limits as a precondition (they are noexcept); check here.
  m.def("plan_time_optimal", [](const MotionState& start, double target, const MotionLimits& l) {
    l.validate("plan_time_optimal");
    return plan_time_optimal(start, target, l);
  }, "start"_a, "target_position"_a, "limits"_a,
        "Fastest motion from start to rest at target_position within the limits");
  m.def("project_into_limits", [](const MotionState& s, const MotionLimits& l) {
    l.validate("project_into_limits");
    return project_into_limits(s, l);
  }, "state"_a, "limits"_a, "Nearest state from which the limits can be kept");
  m.def("scurve_peak_velocity", [](double distance, const MotionLimits& l) {
    l.validate("scurve_peak_velocity");
    return scurve_peak_velocity(std::abs(distance), l);
  }, "distance"_a, "limits"_a, "Peak velocity of the rest-to-rest S-curve over |distance|");
}

void bind_limiters(py::module_& m) {
  py::class_<Saturation> sat(m, "Saturation", "y = min(max(x, lower), upper)");
  sat.def(py::init<double, double>(), "lower"_a, "upper"_a)
      .def_property_readonly("saturated", &Saturation::saturated)
      .def_property_readonly("lower", &Saturation::lower)
      .def_property_readonly("upper", &Saturation::upper)
      .def_property_readonly("output", &Saturation::output)
      .def_property_readonly("rejected_count", &Saturation::rejected_count);
  bind_update<Saturation>(sat, "Saturated x; non-finite x holds the output");

  py::class_<RateLimiter> rl(m, "RateLimiter", "Output rises at most at rise_rate, falls at fall_rate");
  rl.def(py::init<double, double, double, double>(), "rise_rate"_a, "fall_rate"_a, "dt_s"_a,
         "initial"_a = 0.0, "rise_rate, fall_rate [u/s], sample period dt_s [s], initial output")
      .def(py::init([](double rise, double fall, double dt, double initial) {
             warn_deprecated("RateLimiter(dt=...) is deprecated: use dt_s=");
             return RateLimiter(rise, fall, dt, initial);
           }), "rise_rate"_a, "fall_rate"_a, py::kw_only(), "dt"_a, "initial"_a = 0.0,
           "Deprecated spelling dt of dt_s")
      .def("reset", &RateLimiter::reset, "y"_a = 0.0)
      .def_property_readonly("output", &RateLimiter::output)
      .def_property_readonly("limited", &RateLimiter::limited)
      .def_property_readonly("rejected_count", &RateLimiter::rejected_count)
      .def_property_readonly("rise_rate", &RateLimiter::rise_rate)
      .def_property_readonly("fall_rate", &RateLimiter::fall_rate);
  bind_update<RateLimiter>(rl, "One sample; non-finite x holds the output");

  py::class_<JerkLimitedFilter> jf(m, "JerkLimitedFilter", "Online jerk-limited setpoint filter");
  jf.def(py::init<const MotionLimits&, double, double>(), "limits"_a, "dt_s"_a,
           "initial_position"_a = 0.0, "limits, sample period dt_s [s], initial position")
      .def(py::init([](const MotionLimits& limits, double dt, double initial) {
             warn_deprecated("JerkLimitedFilter(dt=...) is deprecated: use dt_s=");
             return JerkLimitedFilter(limits, dt, initial);
           }), "limits"_a, py::kw_only(), "dt"_a, "initial_position"_a = 0.0,
           "Deprecated spelling dt of dt_s")
      .def("update", &JerkLimitedFilter::update, "target"_a, "One sample towards target")
      .def("update", [](JerkLimitedFilter& f, const Array& targets) {
        std::vector<TrajectorySample> s(static_cast<std::size_t>(targets.size()));
        for (py::ssize_t i = 0; i < targets.size(); ++i) {
          s[static_cast<std::size_t>(i)] = f.update(targets.data()[i]);
        }
        return sample_rows(s.data(), s.size(), {targets.size()});
      }, "targets"_a, "One sample per target: shape (n, 4), columns p, v, a, j")
      .def("reset", py::overload_cast<const MotionState&>(&JerkLimitedFilter::reset), "state"_a)
      .def("reset", py::overload_cast<double>(&JerkLimitedFilter::reset), "position"_a)
      .def_property_readonly("state", &JerkLimitedFilter::state)
      .def_property_readonly("target", &JerkLimitedFilter::target)
      .def_property_readonly("time_to_target", &JerkLimitedFilter::time_to_target)
      .def_property_readonly("rejected_count", &JerkLimitedFilter::rejected_count)
      .def_property_readonly("limits", &JerkLimitedFilter::limits)
      .def_property_readonly("dt_s", &JerkLimitedFilter::dt_s, "Sample period [s]");
  def_deprecated_alias(jf, "dt", "dt_s");  // the name before the C++ spelling was adopted
}

void bind_filters(py::module_& m) {
  py::class_<FirstOrderLowPass> lp(m, "FirstOrderLowPass", "First-order low-pass");
  lp.def_static("from_cutoff", [](double fc, double dt, const std::string& d) {
        return FirstOrderLowPass::from_cutoff(fc, dt, parse_low_pass_discretization(d));
      }, "cutoff_hz"_a, "dt_s"_a, "discretization"_a = "tustin",
      "cutoff_hz [Hz], sample period dt_s [s], discretization 'tustin' | 'zoh' | 'forward_euler'")
      .def_static("from_cutoff", [](double fc, double dt, const std::string& d) {
        warn_deprecated("FirstOrderLowPass.from_cutoff(dt=...) is deprecated: use dt_s=");
        return FirstOrderLowPass::from_cutoff(fc, dt, parse_low_pass_discretization(d));
      }, "cutoff_hz"_a, py::kw_only(), "dt"_a, "discretization"_a = "tustin",
      "Deprecated spelling dt of dt_s")
      .def_static("from_time_constant", [](double tau, double dt, const std::string& d) {
        return FirstOrderLowPass::from_time_constant(tau, dt, parse_low_pass_discretization(d));
      }, "tau_s"_a, "dt_s"_a, "discretization"_a = "tustin",
      "time constant tau_s [s], sample period dt_s [s], discretization")
      .def_static("from_time_constant", [](double tau, double dt, const std::string& d) {
        warn_deprecated("FirstOrderLowPass.from_time_constant(tau=..., dt=...) is deprecated: "
                        "use tau_s=, dt_s=");
        return FirstOrderLowPass::from_time_constant(tau, dt, parse_low_pass_discretization(d));
      }, py::kw_only(), "tau"_a, "dt"_a, "discretization"_a = "tustin",
      "Deprecated spellings tau, dt of tau_s, dt_s")
      .def("reset", &FirstOrderLowPass::reset, "x"_a = 0.0)
      .def_property_readonly("output", &FirstOrderLowPass::output)
      .def_property_readonly("pole", &FirstOrderLowPass::pole)
      .def_property_readonly("coefficients", &first_order_ba, "(b, a) as scipy.signal uses them")
      .def_property_readonly("cutoff_hz", &FirstOrderLowPass::cutoff_hz)
      .def_property_readonly("dt_s", &FirstOrderLowPass::dt_s, "Sample period [s]")
      .def_property_readonly("discretization", [](const FirstOrderLowPass& f) {
        return std::string(to_string(f.discretization()));
      })
      .def_property_readonly("rejected_count", &FirstOrderLowPass::rejected_count);
  bind_update<FirstOrderLowPass>(lp, "One sample; non-finite x holds the output");
  def_deprecated_alias(lp, "dt", "dt_s");  // the name before the C++ spelling was adopted

  py::class_<MovingAverage> ma(m, "MovingAverage", "Mean of the last `window` samples");
  ma.def(py::init<std::size_t>(), "window"_a)
      .def("reset", &MovingAverage::reset, "x"_a = 0.0)
      .def_property_readonly("output", &MovingAverage::output)
      .def_property_readonly("window", &MovingAverage::window)
      .def_property_readonly("rejected_count", &MovingAverage::rejected_count);
  bind_update<MovingAverage>(ma, "One sample; non-finite x holds the output");

  py::class_<Biquad> bq(m, "Biquad", "Second-order section, direct form II transposed");
  bq.def(py::init([](const Array& b, const Array& a) { return Biquad(biquad_from_ba(b, a)); }),
         "b"_a, "a"_a, "From scipy-style (b, a) of 3 entries each (normalised by a[0])")
      .def_static("butterworth_low_pass", &Biquad::butterworth_low_pass, "cutoff_hz"_a, "dt_s"_a,
                  "Butterworth low-pass: cutoff_hz [Hz], sample period dt_s [s]")
      .def_static("butterworth_low_pass", [](double fc, double dt) {
        warn_deprecated("Biquad.butterworth_low_pass(dt=...) is deprecated: use dt_s=");
        return Biquad::butterworth_low_pass(fc, dt);
      }, "cutoff_hz"_a, py::kw_only(), "dt"_a, "Deprecated spelling dt of dt_s")
      .def_static("notch", &Biquad::notch, "center_hz"_a, "q"_a, "dt_s"_a,
                  "Notch: center_hz [Hz], quality q, sample period dt_s [s]")
      .def_static("notch", [](double center, double q, double dt) {
        warn_deprecated("Biquad.notch(dt=...) is deprecated: use dt_s=");
        return Biquad::notch(center, q, dt);
      }, "center_hz"_a, "q"_a, py::kw_only(), "dt"_a, "Deprecated spelling dt of dt_s")
      .def("reset", &Biquad::reset, "x"_a = 0.0)
      .def_property_readonly("output", &Biquad::output)
      .def_property_readonly("coefficients", &biquad_ba, "(b, a) as scipy.signal uses them")
      .def_property_readonly("poles", [](const Biquad& f) { return complex_pair(f.poles()); })
      .def_property_readonly("zeros", [](const Biquad& f) { return complex_pair(f.zeros()); })
      .def("magnitude", [](const Biquad& f, const Array& hz, double dt) {
        return map_array(hz, [&](double x) { return f.magnitude(x, dt); });
      }, "frequency_hz"_a, "dt_s"_a, "|H| at each frequency [Hz], sample period dt_s [s]")
      .def("magnitude", [](const Biquad& f, const Array& hz, double dt) {
        warn_deprecated("Biquad.magnitude(dt=...) is deprecated: use dt_s=");
        return map_array(hz, [&](double x) { return f.magnitude(x, dt); });
      }, "frequency_hz"_a, py::kw_only(), "dt"_a, "Deprecated spelling dt of dt_s")
      .def_property_readonly("rejected_count", &Biquad::rejected_count);
  bind_update<Biquad>(bq, "One sample; non-finite x holds the output");
}

void bind_feedforward(py::module_& m) {
  py::class_<InverseDynamicsModel>(m, "InverseDynamicsModel",
                                   "tau = ID(q, qd, qdd); implemented in C++ (PerJointModel, "
                                   "rigid-body models)")
      .def_property_readonly("dof", &InverseDynamicsModel::dof)
      .def("inverse_dynamics", [](InverseDynamicsModel& model, const Array& q, const Array& qd,
                                  const Array& qdd) {
        Eigen::VectorXd tau(model.dof());
        if (!feedforward(model, to_eigen(q, "q"), to_eigen(qd, "qd"), to_eigen(qdd, "qdd"), tau)) {
          throw ArgumentError("q, qd and qdd must each have dof = " +
                                std::to_string(model.dof()) + " entries");
        }
        return tau;
      }, "q"_a, "qd"_a, "qdd"_a);

  py::class_<PerJointModel, InverseDynamicsModel>(
      m, "PerJointModel", "tau_i = M_i qdd_i + b_i qd_i + c_i sign(qd_i)")
      .def(py::init([](const Array& inertia, const Array& viscous, const Array& coulomb) {
             const py::ssize_t n = std::max({inertia.size(), viscous.size(), coulomb.size()});
             return PerJointModel(per_joint(inertia, n, "inertia"),
                                  per_joint(viscous, n, "viscous"), per_joint(coulomb, n, "coulomb"));
           }),
           "inertia"_a, "viscous"_a, "coulomb"_a,
           "Per joint [kg m^2, N m s/rad, N m]; a number applies to every joint (the arrays set dof)")
      .def_property_readonly("inertia", &PerJointModel::inertia)
      .def_property_readonly("viscous", &PerJointModel::viscous)
      .def_property_readonly("coulomb", &PerJointModel::coulomb);

  m.def("feedforward", [](InverseDynamicsModel& model, const Array& q, const Array& qd,
                          const Array& qdd) {
    Eigen::VectorXd u(model.dof());
    if (!feedforward(model, to_eigen(q, "q_d"), to_eigen(qd, "qd_d"), to_eigen(qdd, "qdd_d"), u)) {
      throw ArgumentError("q_d, qd_d and qdd_d must each have model.dof = " +
                            std::to_string(model.dof()) + " entries");
    }
    return u;
  }, "model"_a, "q_d"_a, "qd_d"_a, "qdd_d"_a, "u_ff = ID(q_d, qd_d, qdd_d)");
}

}  // namespace

namespace servoloop::bindings {

void bind_trajectory(py::module_& m) {
  py::module_ t = m.def_submodule(
      "trajectory", "Filters, actuator limits, trajectory generators and feedforward");
  bind_values(t);
  bind_trajectories(t);
  bind_limiters(t);
  bind_filters(t);
  bind_feedforward(t);
}

}  // namespace servoloop::bindings
