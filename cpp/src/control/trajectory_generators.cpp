// Closed-form rest-to-rest generators: S-curve, trapezoid, minimum-jerk quintic.
#include <algorithm>
#include <cmath>
#include <string>
#include <utility>
#include <array>

#include "servoloop/control/minimum_jerk_trajectory.hpp"
#include "servoloop/control/scurve_trajectory.hpp"
#include "servoloop/control/trajectory.hpp"
#include "servoloop/control/trapezoidal_trajectory.hpp"
#include "trajectory_checks.hpp"

namespace servoloop::control {

void MotionLimits::validate(std::string_view who, bool jerk_may_be_infinite) const {
  detail::require_positive(who, "max_velocity", max_velocity);
  detail::require_positive(who, "max_acceleration", max_acceleration);
  detail::require_positive(who, "max_jerk", max_jerk, jerk_may_be_infinite);
}

// ---- S-curve -------------------------------------------------------------------------------

double scurve_peak_velocity(double distance, const MotionLimits& limits) noexcept {
  const double vmax = limits.max_velocity, amax = limits.max_acceleration;
  const double jmax = limits.max_jerk;
  const double v_amax = amax * amax / jmax;  // peak velocity from which amax is just reached
  // Distance of accelerating to v and back to rest without cruise.
  const auto rest_to_rest = [&](double v) {
    return v * (v >= v_amax ? v / amax + amax / jmax : 2.0 * std::sqrt(v / jmax));
  };
  if (distance >= rest_to_rest(vmax)) return vmax;
  if (distance >= rest_to_rest(v_amax)) {
    // v^2/amax + v amax/jmax = distance, in the form without cancellation.
    const double b = amax / jmax;
    return 2.0 * distance / (b + std::sqrt(b * b + 4.0 * distance / amax));
  }
  const double tj = std::cbrt(distance / (2.0 * jmax));  // distance = 2 jmax tj^3
  return jmax * tj * tj;
}

SCurveTrajectory::SCurveTrajectory(double start_position, double end_position,
                                   const MotionLimits& limits)
    : limits_(limits), profile_(MotionState{start_position, 0.0, 0.0}),
      end_position_(end_position) {
  detail::require_finite("SCurveTrajectory", "start_position", start_position);
  detail::require_finite("SCurveTrajectory", "end_position", end_position);
  limits.validate("SCurveTrajectory");
  const double distance = std::abs(end_position - start_position);
  if (distance == 0.0) return;
  const double s = end_position > start_position ? 1.0 : -1.0;
  const double jmax = limits.max_jerk, amax = limits.max_acceleration;
  const double vp = scurve_peak_velocity(distance, limits);
  peak_velocity_ = vp;
  double tj = 0.0, ta = 0.0, tv = 0.0;  // jerk phase, constant-acceleration phase, cruise
  if (vp * jmax >= amax * amax) {
    tj = amax / jmax;
    ta = vp / amax - tj;
  } else {
    tj = vp < limits.max_velocity ? std::cbrt(distance / (2.0 * jmax)) : std::sqrt(vp / jmax);
  }
  if (vp >= limits.max_velocity) tv = std::max(distance / vp - (2.0 * tj + ta), 0.0);
  const double j = s * jmax;
  const std::array<std::pair<double, double>, 7> phases{
      {{tj, j}, {ta, 0.0}, {tj, -j}, {tv, 0.0}, {tj, -j}, {ta, 0.0}, {tj, j}}};
  for (const auto& [d, jerk] : phases) profile_.append(d, jerk);
}

TrajectorySample SCurveTrajectory::sample(double t_s) const noexcept {
  // The end exactly, not the end of 7 integrated segments.
  if (!(t_s < profile_.duration())) return {end_position_, 0.0, 0.0, 0.0};
  return profile_.sample(t_s);
}

std::array<double, 7> SCurveTrajectory::phase_durations() const noexcept {
  std::array<double, 7> out{};
  for (std::size_t i = 0; i < profile_.size() && i < out.size(); ++i) {
    out[i] = profile_.segment(i).duration_s;
  }
  return out;
}

// ---- trapezoid -----------------------------------------------------------------------------

TrapezoidalTrajectory::TrapezoidalTrajectory(double start_position, double end_position,
                                             double max_velocity, double max_acceleration)
    : start_(start_position), end_(end_position), accel_(max_acceleration) {
  detail::require_finite("TrapezoidalTrajectory", "start_position", start_position);
  detail::require_finite("TrapezoidalTrajectory", "end_position", end_position);
  detail::require_positive("TrapezoidalTrajectory", "max_velocity", max_velocity);
  detail::require_positive("TrapezoidalTrajectory", "max_acceleration", max_acceleration);
  const double distance = std::abs(end_position - start_position);
  sign_ = end_position >= start_position ? 1.0 : -1.0;
  if (distance >= max_velocity * max_velocity / max_acceleration) {
    peak_velocity_ = max_velocity;
    accel_s_ = max_velocity / max_acceleration;
    cruise_s_ = distance / max_velocity - accel_s_;
  } else {
    accel_s_ = std::sqrt(distance / max_acceleration);
    peak_velocity_ = max_acceleration * accel_s_;
  }
}

TrajectorySample TrapezoidalTrajectory::sample(double t_s) const noexcept {
  const double total = duration();
  const double t = std::clamp(t_s, 0.0, total);
  if (!(t < total)) return {end_, 0.0, 0.0, 0.0};
  const double s = sign_;
  if (t < accel_s_) return {start_ + s * accel_ * t * t / 2.0, s * accel_ * t, s * accel_, 0.0};
  if (t < accel_s_ + cruise_s_) {
    return {start_ + s * peak_velocity_ * (t - accel_s_ / 2.0), s * peak_velocity_, 0.0, 0.0};
  }
  const double left = total - t;  // from the end, so that the end is exact
  return {end_ - s * accel_ * left * left / 2.0, s * accel_ * left, -s * accel_, 0.0};
}

// ---- minimum jerk --------------------------------------------------------------------------

namespace {
void require_state(const char* field, const MotionState& s) {
  const std::string f(field);
  detail::require_finite("MinimumJerkTrajectory", f + ".position", s.position);
  detail::require_finite("MinimumJerkTrajectory", f + ".velocity", s.velocity);
  detail::require_finite("MinimumJerkTrajectory", f + ".acceleration", s.acceleration);
}
}  // namespace

MinimumJerkTrajectory::MinimumJerkTrajectory(const MotionState& start, const MotionState& end,
                                             double duration_s)
    : duration_s_(duration_s) {
  require_state("start", start);
  require_state("end", end);
  detail::require_positive("MinimumJerkTrajectory", "duration_s", duration_s);
  const double t = duration_s, h = end.position - start.position;
  const double v0 = start.velocity, v1 = end.velocity;
  const double a0 = start.acceleration, a1 = end.acceleration;
  // The quintic meeting p, v, a at both ends (the Euler-Lagrange solution of min int j^2).
  c_ = {start.position,
        v0,
        a0 / 2.0,
        (20.0 * h - (8.0 * v1 + 12.0 * v0) * t - (3.0 * a0 - a1) * t * t) / (2.0 * t * t * t),
        (-30.0 * h + (14.0 * v1 + 16.0 * v0) * t + (3.0 * a0 - 2.0 * a1) * t * t) /
            (2.0 * t * t * t * t),
        (12.0 * h - 6.0 * (v1 + v0) * t + (a1 - a0) * t * t) / (2.0 * t * t * t * t * t)};
}

MinimumJerkTrajectory MinimumJerkTrajectory::from_limits(double start_position,
                                                         double end_position,
                                                         const MotionLimits& limits) {
  detail::require_finite("MinimumJerkTrajectory", "start_position", start_position);
  detail::require_finite("MinimumJerkTrajectory", "end_position", end_position);
  limits.validate("MinimumJerkTrajectory");
  const double d = std::abs(end_position - start_position);
  if (d == 0.0) {
    MinimumJerkTrajectory still;
    still.c_[0] = start_position;
    return still;
  }
  // Peaks of the rest-to-rest quintic: |v| 15/8 d/T, |a| 10/sqrt(3) d/T^2, |j| 60 d/T^3.
  const double t = std::max({15.0 / 8.0 * d / limits.max_velocity,
                             std::sqrt(10.0 / std::sqrt(3.0) * d / limits.max_acceleration),
                             std::cbrt(60.0 * d / limits.max_jerk)});
  return MinimumJerkTrajectory({start_position, 0.0, 0.0}, {end_position, 0.0, 0.0}, t);
}

TrajectorySample MinimumJerkTrajectory::sample(double t_s) const noexcept {
  const double t = std::clamp(t_s, 0.0, duration_s_);
  const auto& c = c_;
  return {c[0] + t * (c[1] + t * (c[2] + t * (c[3] + t * (c[4] + t * c[5])))),
          c[1] + t * (2.0 * c[2] + t * (3.0 * c[3] + t * (4.0 * c[4] + t * 5.0 * c[5]))),
          2.0 * c[2] + t * (6.0 * c[3] + t * (12.0 * c[4] + t * 20.0 * c[5])),
          6.0 * c[3] + t * (24.0 * c[4] + t * 60.0 * c[5])};
}

}  // namespace servoloop::control
