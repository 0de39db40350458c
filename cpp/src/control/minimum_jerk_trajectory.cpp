// Minimum-jerk quintic, rest-to-rest or between full states.
#include "servoloop/control/minimum_jerk_trajectory.hpp"

#include <algorithm>
#include <cmath>
#include <string>

#include "checks.hpp"

namespace servoloop::control {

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
