#pragma once
// Trapezoidal velocity profile, time-optimal rest to rest under |v| <= vmax and |a| <= amax:
// accelerate at amax, cruise at vmax, decelerate at amax; triangular (no cruise, peak velocity
// sqrt(distance amax)) when the distance is shorter than vmax^2/amax. The acceleration steps,
// so the jerk is impulsive at the 2 or 4 switching instants and reported as 0 between them.
#include "servoloop/control/trajectory.hpp"

namespace servoloop::control {

/// Rest-to-rest trapezoidal (or triangular) velocity profile.
class TrapezoidalTrajectory final : public Trajectory {
 public:
  /// Throws ConfigError for non-finite positions or vmax, amax not finite and > 0.
  TrapezoidalTrajectory(double start_position, double end_position, double max_velocity,
                        double max_acceleration);

  double duration() const noexcept override { return 2.0 * accel_s_ + cruise_s_; }
  TrajectorySample sample(double t_s) const noexcept override;

  /// Peak |velocity| [u/s]: vmax, or sqrt(distance amax) when triangular.
  double peak_velocity() const noexcept { return peak_velocity_; }
  /// Duration of the acceleration phase (equal to the deceleration phase) [s].
  double acceleration_time() const noexcept { return accel_s_; }
  /// Duration of the cruise phase [s] (0 when triangular).
  double cruise_time() const noexcept { return cruise_s_; }
  /// True when vmax is not reached.
  bool triangular() const noexcept { return cruise_s_ <= 0.0; }

 private:
  double start_ = 0.0, end_ = 0.0, sign_ = 1.0;
  double accel_ = 0.0;  // amax [u/s^2]
  double peak_velocity_ = 0.0, accel_s_ = 0.0, cruise_s_ = 0.0;
};

}  // namespace servoloop::control
