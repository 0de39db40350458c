// Closed-form rest-to-rest S-curve (seven jerk phases).
#include "servoloop/control/scurve_trajectory.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <utility>

#include "checks.hpp"

namespace servoloop::control {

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

}  // namespace servoloop::control
