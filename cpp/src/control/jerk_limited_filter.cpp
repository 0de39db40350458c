// Online jerk-limited setpoint filter: plan (when the target changes), then follow the plan.
#include <algorithm>
#include <cmath>

#include "servoloop/control/jerk_limited_filter.hpp"
#include "checks.hpp"

namespace servoloop::control {

JerkLimitedFilter::JerkLimitedFilter(const MotionLimits& limits, double dt_s,
                                     double initial_position)
    : limits_(limits), dt_s_(dt_s), state_{initial_position, 0.0, 0.0},
      target_(initial_position) {
  limits.validate("JerkLimitedFilter");
  detail::require_positive("JerkLimitedFilter", "dt_s", dt_s);
  detail::require_finite("JerkLimitedFilter", "initial_position", initial_position);
}

TrajectorySample JerkLimitedFilter::update(double target) noexcept {
  if (!std::isfinite(target)) {
    ++rejected_;
    target = target_;
  }
  const double a_before = state_.acceleration;
  if (!planned_ || target != target_) {
    profile_ = plan_time_optimal(state_, target, limits_);
    target_ = target;
    elapsed_s_ = 0.0;
    planned_ = true;
  }
  elapsed_s_ += dt_s_;
  const double total = profile_.duration();
  if (!(elapsed_s_ < total)) {
    state_ = {target_, 0.0, 0.0};  // arrived: exactly, not up to the plan's round-off
  } else {
    const TrajectorySample s = profile_.sample(elapsed_s_);
    // Round-off may put the plan an ulp outside the limits; the output never is.
    state_ = {s.position, std::clamp(s.velocity, -limits_.max_velocity, limits_.max_velocity),
              std::clamp(s.acceleration, -limits_.max_acceleration, limits_.max_acceleration)};
  }
  remaining_s_ = std::max(total - elapsed_s_, 0.0);
  return {state_.position, state_.velocity, state_.acceleration,
          (state_.acceleration - a_before) / dt_s_};
}

bool JerkLimitedFilter::reset(const MotionState& state) noexcept {
  if (!std::isfinite(state.position) || !std::isfinite(state.velocity) ||
      !std::isfinite(state.acceleration)) {
    return false;
  }
  state_ = project_into_limits(state, limits_);
  target_ = state_.position;
  planned_ = false;
  remaining_s_ = 0.0;
  return state_.velocity == state.velocity && state_.acceleration == state.acceleration;
}

}  // namespace servoloop::control
