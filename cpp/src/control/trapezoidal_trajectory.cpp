// Closed-form rest-to-rest trapezoid.
#include "servoloop/control/trapezoidal_trajectory.hpp"

#include <algorithm>
#include <cmath>

#include "checks.hpp"

namespace servoloop::control {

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

}  // namespace servoloop::control
