#pragma once
// RobotPlant: a multi-joint rigid-body robot (a dynamics::Model, usually from URDF) as the plant
// of several simulated drives, one per moving joint. Each drive writes its joint torque during
// its sub-step; then the runner calls step() once, which integrates the coupled dynamics
// qdd = ABA(q, qd, tau - b qd) with semi-implicit Euler. step() is noexcept and allocation-free.
// See docs/simulator.md "Robot plant".
#include <cstddef>

#include <Eigen/Core>

#include "servoloop/dynamics/data.hpp"
#include "servoloop/dynamics/model.hpp"

namespace servoloop::sim {

class RobotPlant {
 public:
  /// Starts at rest at q0 [rad|m] (empty: all zeros) with per-joint viscous friction
  /// viscous [N m s/rad] (empty: none; one value: every joint). Throws ConfigError for sizes that
  /// do not match model.nv(), non-finite values or negative friction.
  explicit RobotPlant(dynamics::Model model, const Eigen::VectorXd& viscous = {},
                      const Eigen::VectorXd& q0 = {});

  /// Number of joints (= model coordinates).
  std::size_t size() const noexcept { return model_.nv(); }

  /// Torque joint i applies from now on [N m|N] (NaN as 0); ignored for i >= size().
  void set_torque(std::size_t i, double torque) noexcept;

  /// Advance by dt_s [s] with the torques last set.
  void step(double dt_s) noexcept;

  /// Place the robot at rest at q [rad|m] (size must match; otherwise ignored).
  void reset(const Eigen::VectorXd& q) noexcept;

  const dynamics::Model& model() const noexcept { return model_; }
  const Eigen::VectorXd& q() const noexcept { return q_; }    ///< positions [rad|m]
  const Eigen::VectorXd& qd() const noexcept { return qd_; }  ///< velocities [rad/s|m/s]
  const Eigen::VectorXd& tau() const noexcept { return tau_; }  ///< applied torques [N m|N]
  const Eigen::VectorXd& viscous() const noexcept { return viscous_; }  ///< b [N m s/rad]

 private:
  dynamics::Model model_;
  dynamics::Data data_;
  Eigen::VectorXd q_, qd_, tau_, viscous_, net_;  // net_: tau - b qd, scratch
};

}  // namespace servoloop::sim
