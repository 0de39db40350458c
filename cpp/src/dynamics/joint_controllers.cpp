// The control::Controller adapters.
#include "servoloop/dynamics/joint_controllers.hpp"

#include <algorithm>
#include <cmath>
#include <string>
#include <utility>

#include "servoloop/core/error.hpp"

namespace servoloop::dynamics {

TorqueController::TorqueController(std::size_t joints, Eigen::VectorXd torque_limit_nm)
    : limit_(std::move(torque_limit_nm)) {
  const auto n = static_cast<Eigen::Index>(joints);
  if (limit_.size() != n) {
    throw ConfigError("torque controller: torque_limit_nm has " + std::to_string(limit_.size()) +
                      " entries, expected one per joint (" + std::to_string(n) + ")");
  }
  for (Eigen::Index i = 0; i < n; ++i) {
    if (!(limit_[i] > 0.0)) {
      throw ConfigError("torque controller: torque_limit_nm[" + std::to_string(i) +
                        "] must be > 0 (use infinity for no limit)");
    }
  }
  for (auto* v : {&q_, &qd_, &q_d_, &qd_d_, &qdd_d_, &tau_ff_}) *v = Eigen::VectorXd::Zero(n);
}

void TorqueController::update(std::span<const JointState> states,
                              std::span<const Setpoint> setpoints,
                              std::span<JointCommand> commands) noexcept {
  const std::size_t n = size();
  if (commands.size() != n) return;  // nowhere to write: the loop sized it wrong
  for (auto& c : commands) c = JointCommand{};
  if (states.size() != n || setpoints.size() != n) return;
  for (std::size_t i = 0; i < n; ++i) {
    const auto k = static_cast<Eigen::Index>(i);
    q_[k] = states[i].position_rad;
    qd_[k] = states[i].velocity_rad_s;
    q_d_[k] = setpoints[i].position_rad;
    qd_d_[k] = setpoints[i].velocity_rad_s;
    qdd_d_[k] = setpoints[i].acceleration_rad_s2;
    tau_ff_[k] = setpoints[i].torque_ff_nm;
  }
  const Eigen::VectorXd* tau = law();
  if (tau == nullptr || !tau_ff_.allFinite()) return;
  for (std::size_t i = 0; i < n; ++i) {
    const auto k = static_cast<Eigen::Index>(i);
    commands[i].position_rad = q_d_[k];
    commands[i].velocity_rad_s = qd_d_[k];
    commands[i].torque_nm = std::clamp((*tau)[k] + tau_ff_[k], -limit_[k], limit_[k]);
  }
}

ComputedTorqueController::ComputedTorqueController(Model model, Eigen::VectorXd kp, Eigen::VectorXd kd,
                                                   Eigen::VectorXd torque_limit_nm)
    : TorqueController(model.nv(), std::move(torque_limit_nm)),
      law_(std::move(model), std::move(kp), std::move(kd)) {}

const Eigen::VectorXd* ComputedTorqueController::law() noexcept {
  const Eigen::VectorXd& tau = law_.update(q_, qd_, q_d_, qd_d_, qdd_d_);
  return law_.ok() ? &tau : nullptr;
}

GravityPdController::GravityPdController(Model model, Eigen::VectorXd kp, Eigen::VectorXd kd,
                                         Eigen::VectorXd torque_limit_nm)
    : TorqueController(model.nv(), std::move(torque_limit_nm)),
      law_(std::move(model), std::move(kp), std::move(kd)) {}

const Eigen::VectorXd* GravityPdController::law() noexcept {
  const Eigen::VectorXd& tau = law_.update(q_, qd_, q_d_, qd_d_);
  return law_.ok() ? &tau : nullptr;
}

}  // namespace servoloop::dynamics
