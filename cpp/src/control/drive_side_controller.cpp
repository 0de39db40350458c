#include "servoloop/control/drive_side_controller.hpp"

#include <algorithm>
#include <cmath>
#include <string>
#include <utility>

#include "servoloop/core/error.hpp"

namespace servoloop::control {

DriveSideController::DriveSideController(CommandMode mode, std::vector<DriveSideJoint> joints,
                                         Feedforward feedforward, std::unique_ptr<InverseDynamicsModel> model)
    : mode_(mode), joints_(std::move(joints)), feedforward_(feedforward), model_(std::move(model)) {
  if (mode_ == CommandMode::kTorque) throw ConfigError("DriveSideController: mode must be position or velocity");
  const auto n = static_cast<Eigen::Index>(joints_.size());
  if (feedforward_ != Feedforward::kNone) {
    if (model_ == nullptr) throw ConfigError("DriveSideController: a gravity or inverse_dynamics feedforward needs a model");
    if (model_->dof() != n) {
      throw ConfigError("DriveSideController: the model has " + std::to_string(model_->dof()) + " joints, the controller " +
                        std::to_string(n));
    }
  }
  for (std::size_t i = 0; i < joints_.size(); ++i) {
    const DriveSideJoint& j = joints_[i];
    const bool gains_ok = std::isfinite(j.kp_nm_per_rad) && j.kp_nm_per_rad >= 0.0 &&
                          std::isfinite(j.kd_nm_s_per_rad) && j.kd_nm_s_per_rad >= 0.0;
    if (!gains_ok || !(j.torque_limit_nm > 0.0)) {
      throw ConfigError("DriveSideController: joint " + std::to_string(i) +
                        ": kp, kd must be finite and >= 0, torque_limit_nm > 0");
    }
  }
  for (auto* v : {&q_, &qd_, &qdd_, &tau_}) *v = Eigen::VectorXd::Zero(n);
}

void DriveSideController::update(std::span<const JointState> states, std::span<const Setpoint> setpoints,
                                 std::span<JointCommand> commands) noexcept {
  // The drive closes the loop on its own measurement; states only serve the fallback below.
  const std::size_t n = size();
  if (commands.size() != n) return;
  if (setpoints.size() != n) {
    // No target: each joint is asked to stay where it is measured (a zero target would have a
    // position-mode drive seek 0), with no torque.
    for (std::size_t i = 0; i < n; ++i) {
      commands[i] = JointCommand{};
      if (i < states.size()) commands[i].position_rad = states[i].position_rad;
    }
    return;
  }
  bool model_ok = false;
  if (feedforward_ != Feedforward::kNone) {
    const bool full = feedforward_ == Feedforward::kInverseDynamics;
    for (std::size_t i = 0; i < n; ++i) {
      const auto k = static_cast<Eigen::Index>(i);
      q_[k] = setpoints[i].position_rad;
      qd_[k] = full ? setpoints[i].velocity_rad_s : 0.0;
      qdd_[k] = full ? setpoints[i].acceleration_rad_s2 : 0.0;
    }
    model_ok = q_.allFinite() && qd_.allFinite() && qdd_.allFinite();
    if (model_ok) {
      model_->inverse_dynamics(q_, qd_, qdd_, tau_);
      model_ok = tau_.allFinite();
    }
  }
  for (std::size_t i = 0; i < n; ++i) {
    const Setpoint& sp = setpoints[i];
    const DriveSideJoint& j = joints_[i];
    JointCommand& c = commands[i];
    c.position_rad = sp.position_rad;
    c.velocity_rad_s = sp.velocity_rad_s;
    c.kp_nm_per_rad = mode_ == CommandMode::kPosition ? j.kp_nm_per_rad : 0.0;
    c.kd_nm_s_per_rad = j.kd_nm_s_per_rad;
    const double ff = model_ok ? tau_[static_cast<Eigen::Index>(i)] : 0.0;
    c.torque_nm = std::clamp(ff + sp.torque_ff_nm, -j.torque_limit_nm, j.torque_limit_nm);
  }
}

}  // namespace servoloop::control
