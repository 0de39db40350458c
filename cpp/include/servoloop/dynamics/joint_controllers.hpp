#pragma once
// control::Controller adapters, for the control loop: a group of joints in coordinate order of
// the Model, measured states and setpoints in, pure torque commands out (kp = kd = 0,
// torque_nm = law + setpoint torque_ff_nm, clipped to +-torque_limit_nm). Bad input (NaN state,
// wrong span sizes) commands zero torque.

#include "servoloop/control/controller.hpp"
#include "servoloop/dynamics/controllers.hpp"

namespace servoloop::dynamics {

/// Shared plumbing of the adapters: spans to vectors, the law, limits, commands.
class TorqueController : public control::Controller {
 public:
  std::size_t size() const noexcept final { return static_cast<std::size_t>(limit_.size()); }
  void update(std::span<const JointState> states, std::span<const Setpoint> setpoints,
              std::span<JointCommand> commands) noexcept final;
  void reset() noexcept override {}

 protected:
  /// torque_limit_nm: one entry > 0 per joint [N m|N] (infinity for none); ConfigError otherwise.
  TorqueController(std::size_t joints, Eigen::VectorXd torque_limit_nm);
  /// The law on q_, qd_, q_d_, qd_d_, qdd_d_; nullptr when it rejected its input.
  virtual const Eigen::VectorXd* law() noexcept = 0;

  Eigen::VectorXd q_, qd_, q_d_, qd_d_, qdd_d_;

 private:
  Eigen::VectorXd limit_, tau_ff_;
};

/// ComputedTorque behind control::Controller.
class ComputedTorqueController final : public TorqueController {
 public:
  ComputedTorqueController(Model model, Eigen::VectorXd kp, Eigen::VectorXd kd, Eigen::VectorXd torque_limit_nm);

 private:
  const Eigen::VectorXd* law() noexcept override;
  ComputedTorque law_;
};

/// GravityPd behind control::Controller.
class GravityPdController final : public TorqueController {
 public:
  GravityPdController(Model model, Eigen::VectorXd kp, Eigen::VectorXd kd, Eigen::VectorXd torque_limit_nm);

 private:
  const Eigen::VectorXd* law() noexcept override;
  GravityPd law_;
};

}  // namespace servoloop::dynamics
