#pragma once
// Jerk-limited S-curve, time-optimal rest to rest: up to 7 phases (jerk +j, 0, -j, cruise,
// -j, 0, +j), with the degenerate cases where the peak velocity stays below vmax (no cruise)
// or the peak acceleration below amax (no constant-acceleration phases), in closed form.
#include <array>

#include "servoloop/control/jerk_profile.hpp"
#include "servoloop/control/trajectory.hpp"

namespace servoloop::control {

/// Rest-to-rest motion from start to end position in minimum time under `limits`.
class SCurveTrajectory final : public Trajectory {
 public:
  /// Throws ConfigError for non-finite positions or limits that are not finite and > 0.
  SCurveTrajectory(double start_position, double end_position, const MotionLimits& limits);

  double duration() const noexcept override { return profile_.duration(); }
  TrajectorySample sample(double t_s) const noexcept override;

  /// Peak |velocity| reached [u/s] (vmax when there is a cruise phase).
  double peak_velocity() const noexcept { return peak_velocity_; }
  /// Durations of the 7 phases [s] (zeros for the phases a degenerate case skips).
  std::array<double, 7> phase_durations() const noexcept;
  /// The limits it was planned for.
  const MotionLimits& limits() const noexcept { return limits_; }
  /// The underlying constant-jerk segments.
  const JerkProfile& profile() const noexcept { return profile_; }

 private:
  MotionLimits limits_;
  double peak_velocity_ = 0.0;
  JerkProfile profile_;
  double end_position_ = 0.0;
};

/// Peak velocity [u/s] of the time-optimal rest-to-rest S-curve over distance >= 0 [u].
double scurve_peak_velocity(double distance, const MotionLimits& limits) noexcept;

}  // namespace servoloop::control
