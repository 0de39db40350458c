#pragma once
// Piecewise-constant-jerk motion (at most 7 segments) and the time-optimal planner behind the
// S-curve and the online jerk-limited filter: from any state within the limits to a target
// position at rest, as fast as |v| <= vmax, |a| <= amax and |j| <= jmax allow (the profiles of
// Ruckig's position interface for one axis; durations agree with the ruckig package, see
// docs/limits_and_trajectories.md).
#include <array>
#include <cstddef>

#include "servoloop/control/trajectory.hpp"

namespace servoloop::control {

/// Motion from a start state through segments of constant jerk. Fixed capacity, no allocation.
class JerkProfile final : public Trajectory {
 public:
  /// Enough for accelerate (3) + cruise (1) + decelerate (3).
  static constexpr std::size_t kMaxSegments = 7;

  /// One segment of constant jerk.
  struct Segment {
    double start_s = 0.0;     ///< time the segment begins [s]
    double duration_s = 0.0;  ///< [s]
    double jerk = 0.0;        ///< [u/s^3]
    MotionState start;        ///< state at start_s
  };

  /// A profile of zero length resting at `start`.
  explicit JerkProfile(MotionState start = {}) noexcept;

  /// Adds a segment after the last (negative durations count as 0). False, and no change, when
  /// all kMaxSegments are used.
  bool append(double duration_s, double jerk) noexcept;
  /// Adds up to 3 segments taking the end state's (v, a) to (target_velocity, 0) in minimum
  /// time under |a| <= max_acceleration and |j| <= max_jerk; the end |a| must be within the
  /// limit. False when the capacity would be exceeded (then nothing is added).
  bool append_velocity_change(double target_velocity, double max_acceleration,
                              double max_jerk) noexcept;

  double duration() const noexcept override;
  TrajectorySample sample(double t_s) const noexcept override;

  /// State at the start.
  MotionState start() const noexcept { return start_; }
  /// State at the end of the last segment.
  MotionState end() const noexcept { return end_; }
  /// Number of segments.
  std::size_t size() const noexcept { return size_; }
  /// Segment i (i < size()).
  const Segment& segment(std::size_t i) const noexcept { return segments_[i]; }

 private:
  std::array<Segment, kMaxSegments> segments_{};
  std::size_t size_ = 0;
  MotionState start_, end_;
};

/// State at time t [s] after `s` under constant jerk [u/s^3].
MotionState advance(const MotionState& s, double jerk, double t_s) noexcept;

/// Fastest motion from `start` to rest at target_position [u] within `limits` (finite, > 0).
/// A start outside the limits is first projected into them (see project_into_limits).
/// noexcept and allocation-free: one parameter of the profile family is found by a bracketing
/// root search (a few microseconds).
JerkProfile plan_time_optimal(const MotionState& start, double target_position,
                              const MotionLimits& limits) noexcept;

/// The nearest state from which the limits can still be kept: |a| <= amax, |v| <= vmax and
/// |v + a|a|/(2 jmax)| <= vmax (the velocity reached when a is brought to 0 at once).
MotionState project_into_limits(const MotionState& s, const MotionLimits& limits) noexcept;

}  // namespace servoloop::control
