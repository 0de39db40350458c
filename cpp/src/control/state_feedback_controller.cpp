#include "servoloop/control/state_feedback_controller.hpp"

#include <algorithm>
#include <cmath>
#include <string>

#include "servoloop/core/error.hpp"

namespace servoloop::control {

StateFeedbackController::StateFeedbackController(Eigen::MatrixXd gain, std::vector<double> torque_limits_nm)
    : gain_(std::move(gain)), limits_(std::move(torque_limits_nm)) {
  const auto n = static_cast<Eigen::Index>(limits_.size());
  if (n == 0 || gain_.rows() != n || gain_.cols() != 2 * n) {
    throw ConfigError("state feedback: gain is " + std::to_string(gain_.rows()) + " x " +
                      std::to_string(gain_.cols()) + ", expected " + std::to_string(n) + " x " +
                      std::to_string(2 * n) + " for " + std::to_string(n) + " joint(s)");
  }
  if (!gain_.allFinite()) throw ConfigError("state feedback: gain has a non-finite entry");
  for (const double l : limits_) {
    if (!(l > 0.0)) throw ConfigError("state feedback: torque limits must be > 0 N m");
  }
  error_.setZero(2 * n);
  torque_.setZero(n);
}

void StateFeedbackController::update(std::span<const JointState> states, std::span<const Setpoint> setpoints,
                                     std::span<JointCommand> commands) noexcept {
  const std::size_t n = limits_.size();
  for (std::size_t i = 0; i < n; ++i) {
    error_(static_cast<Eigen::Index>(i)) = setpoints[i].position_rad - states[i].position_rad;
    error_(static_cast<Eigen::Index>(n + i)) = setpoints[i].velocity_rad_s - states[i].velocity_rad_s;
  }
  torque_.noalias() = gain_ * error_;
  for (std::size_t i = 0; i < n; ++i) {
    const double tau = torque_(static_cast<Eigen::Index>(i)) + setpoints[i].torque_ff_nm;
    // A NaN state must not become a NaN torque: command nothing (the supervisor faults on it).
    commands[i] = JointCommand{};
    commands[i].torque_nm = std::isfinite(tau) ? std::clamp(tau, -limits_[i], limits_[i]) : 0.0;
  }
}

}  // namespace servoloop::control
