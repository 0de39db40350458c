#pragma once
// Online jerk-limited setpoint filter (third order): whenever the target changes it plans the
// fastest motion from its current state to rest at the new target (plan_time_optimal, as
// Ruckig does online) and then advances one period per sample along that plan. A moving
// target is re-planned every sample. The output never exceeds vmax, amax or jmax: the plan
// respects them between samples too, so (a_k+1 - a_k)/dt <= jmax. A constant target is reached
// at rest, without overshoot, after the time-optimal duration rounded up to whole samples.
#include <cstdint>

#include "servoloop/control/jerk_profile.hpp"
#include "servoloop/control/trajectory.hpp"

namespace servoloop::control {

/// Third-order setpoint filter; update() is noexcept and allocation-free.
class JerkLimitedFilter {
 public:
  /// limits finite and > 0, dt_s finite and > 0, initial position finite (at rest); throws
  /// ConfigError otherwise.
  JerkLimitedFilter(const MotionLimits& limits, double dt_s, double initial_position = 0.0);

  /// One sample towards target [u]; returns the new state and the jerk applied on average
  /// over the period, (a_k+1 - a_k)/dt. A non-finite target is counted and the previous
  /// target kept.
  TrajectorySample update(double target) noexcept;

  /// Restart from a state; one outside the limits is projected into them (returns false).
  /// A non-finite state is rejected (false, no change).
  bool reset(const MotionState& state) noexcept;
  /// Restart at rest at position [u] (the target becomes that position).
  bool reset(double position) noexcept { return reset(MotionState{position, 0.0, 0.0}); }

  /// Current state.
  const MotionState& state() const noexcept { return state_; }
  /// Target in use [u].
  double target() const noexcept { return target_; }
  /// Time the current plan needs to reach the target [s] (0 when there).
  double time_to_target() const noexcept { return remaining_s_; }
  /// Non-finite targets ignored since construction.
  std::uint64_t rejected_count() const noexcept { return rejected_; }
  const MotionLimits& limits() const noexcept { return limits_; }
  double dt_s() const noexcept { return dt_s_; }

 private:
  MotionLimits limits_;
  double dt_s_ = 0.0;
  MotionState state_;
  JerkProfile profile_;    // plan towards target_ from the state at the last re-plan
  double elapsed_s_ = 0.0;  // time along profile_
  bool planned_ = false;
  double target_ = 0.0;
  double remaining_s_ = 0.0;
  std::uint64_t rejected_ = 0;
};

}  // namespace servoloop::control
