#pragma once
// StateFeedbackController: full-state feedback over a group of N joints on the state
// x = [q_1..q_N, qd_1..qd_N]: tau = tau_ff + K (x_ref - x), each torque clamped to its joint's
// limit. K comes from anywhere (lti::lqr, lti::place, by hand); x_ref is the setpoints'
// position and velocity, tau_ff their feedforward torque. update() is allocation-free.
#include <Eigen/Core>
#include <span>
#include <vector>

#include "servoloop/control/controller.hpp"

namespace servoloop::control {

class StateFeedbackController final : public Controller {
 public:
  /// gain: N x 2N [N m/rad | N m s/rad]; torque_limits_nm: N positive bounds on |tau| [N m].
  /// Throws ConfigError for a wrong shape, a non-finite gain or a non-positive limit.
  StateFeedbackController(Eigen::MatrixXd gain, std::vector<double> torque_limits_nm);

  std::size_t size() const noexcept override { return limits_.size(); }
  void update(std::span<const JointState> states, std::span<const Setpoint> setpoints,
              std::span<JointCommand> commands) noexcept override;
  /// Stateless: nothing to forget.
  void reset() noexcept override {}

  const Eigen::MatrixXd& gain() const noexcept { return gain_; }

 private:
  Eigen::MatrixXd gain_;
  std::vector<double> limits_;
  Eigen::VectorXd error_;   // x_ref - x, preallocated
  Eigen::VectorXd torque_;  // K error, preallocated
};

}  // namespace servoloop::control
