#pragma once
// Model-based joint-space control laws on a rigid-body Model. update() is noexcept and
// allocation-free; a wrong-sized or non-finite input gives zero torque and ok() = false (never
// a NaN torque).
#include <initializer_list>

#include "servoloop/dynamics/algorithms.hpp"

namespace servoloop::dynamics {

/// Computed torque (feedback linearization of a manipulator):
/// tau = M(q) (qdd_d + Kd (qd_d - qd) + Kp (q_d - q)) + C(q, qd) qd + g(q), one RNEA pass.
/// On the model the error e = q_d - q then obeys e'' + Kd e' + Kp e = 0 per joint.
class ComputedTorque {
 public:
  /// kp [1/s^2] and kd [1/s] per joint (size model.nv(), finite, >= 0); ConfigError otherwise.
  ComputedTorque(Model model, Eigen::VectorXd kp, Eigen::VectorXd kd);

  /// Positions [rad|m], velocities [rad/s|m/s], desired acceleration [rad/s^2|m/s^2]; torque [N m|N].
  const Eigen::VectorXd& update(const VecRef& q, const VecRef& qd, const VecRef& q_d,
                                const VecRef& qd_d, const VecRef& qdd_d) noexcept;
  /// False when the last update() had bad input (and returned zero torque).
  bool ok() const noexcept { return ok_; }
  const Model& model() const noexcept { return model_; }

 private:
  Model model_;
  Data data_;
  Eigen::VectorXd kp_, kd_, qdd_ref_, tau_;
  bool ok_ = true;
};

/// Gravity compensation + PD: tau = g(q) + Kp (q_d - q) + Kd (qd_d - qd).
class GravityPd {
 public:
  /// kp [N m/rad|N/m] and kd [N m s/rad|N s/m] per joint (finite, >= 0); ConfigError otherwise.
  GravityPd(Model model, Eigen::VectorXd kp, Eigen::VectorXd kd);

  /// Torque [N m|N] for the measured (q, qd) and desired (q_d, qd_d).
  const Eigen::VectorXd& update(const VecRef& q, const VecRef& qd, const VecRef& q_d,
                                const VecRef& qd_d) noexcept;
  bool ok() const noexcept { return ok_; }
  const Model& model() const noexcept { return model_; }

 private:
  Model model_;
  Data data_;
  Eigen::VectorXd kp_, kd_, tau_;
  bool ok_ = true;
};

namespace detail {
/// Throws ConfigError unless `gains` has `n` finite entries >= 0.
void check_gains(const char* who, const char* name, const Eigen::VectorXd& gains, std::size_t n);
/// True when every vector has size n and finite entries.
bool valid_inputs(std::initializer_list<const VecRef*> inputs, Eigen::Index n) noexcept;
}  // namespace detail

}  // namespace servoloop::dynamics
