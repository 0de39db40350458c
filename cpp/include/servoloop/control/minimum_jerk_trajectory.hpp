#pragma once
// Minimum-jerk motion: the quintic polynomial that minimises the integral of squared jerk
// between given boundary states over a given duration (Flash & Hogan 1985). Rest to rest it is
// p0 + (p1 - p0)(10 s^3 - 15 s^4 + 6 s^5), s = t/T, with peak |v| = 1.875 D/T, peak
// |a| = (10/sqrt(3)) D/T^2 and peak |j| = 60 D/T^3 for D = |p1 - p0|.
#include <array>

#include "servoloop/control/trajectory.hpp"

namespace servoloop::control {

/// Quintic between two boundary states.
class MinimumJerkTrajectory final : public Trajectory {
 public:
  /// Throws ConfigError for non-finite states or a duration that is not finite and > 0.
  MinimumJerkTrajectory(const MotionState& start, const MotionState& end, double duration_s);
  /// Rest to rest in the shortest duration whose peak |v|, |a|, |j| stay within `limits`
  /// (all finite and > 0). Equal positions give a motion of zero duration.
  static MinimumJerkTrajectory from_limits(double start_position, double end_position,
                                           const MotionLimits& limits);

  double duration() const noexcept override { return duration_s_; }
  TrajectorySample sample(double t_s) const noexcept override;

  /// Coefficients c0..c5 of p(t) = sum c_k t^k, t in [0, duration] [u/s^k].
  const std::array<double, 6>& coefficients() const noexcept { return c_; }

 private:
  MinimumJerkTrajectory() = default;
  std::array<double, 6> c_{};
  double duration_s_ = 0.0;
};

}  // namespace servoloop::control
