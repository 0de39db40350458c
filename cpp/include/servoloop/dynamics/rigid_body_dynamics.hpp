#pragma once
// The control toolkit's feedforward interface on a rigid-body model: with
// control::feedforward(model, q_d, qd_d, qdd_d, u) this gives u_ff = M(q_d) qdd_d + C qd_d + g.
#include <utility>

#include "servoloop/control/feedforward.hpp"
#include "servoloop/dynamics/algorithms.hpp"

namespace servoloop::dynamics {

class RigidBodyDynamics final : public control::InverseDynamicsModel {
 public:
  explicit RigidBodyDynamics(Model model) : model_(std::move(model)), data_(model_) {}

  Eigen::Index dof() const noexcept override { return static_cast<Eigen::Index>(model_.nv()); }
  /// tau = rnea(q, qd, qdd) [N m|N].
  void inverse_dynamics(const VecRef& q, const VecRef& qd, const VecRef& qdd,
                        Eigen::Ref<Eigen::VectorXd> tau_out) noexcept override {
    tau_out = rnea(model_, data_, q, qd, qdd);
  }
  const Model& model() const noexcept { return model_; }

 private:
  Model model_;
  Data data_;
};

}  // namespace servoloop::dynamics
