// Checks shared by the trajectory generators.
#include "servoloop/control/trajectory.hpp"

#include "checks.hpp"

namespace servoloop::control {

void MotionLimits::validate(std::string_view who, bool jerk_may_be_infinite) const {
  detail::require_positive(who, "max_velocity", max_velocity);
  detail::require_positive(who, "max_acceleration", max_acceleration);
  detail::require_positive(who, "max_jerk", max_jerk, jerk_may_be_infinite);
}

}  // namespace servoloop::control
