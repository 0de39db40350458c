#pragma once
// Model-based feedforward (the control discussion's section 4.1): with a trajectory x_d(t) and
// a model of the plant, the input it needs is u_ff = M(x_d) xdd_d (+ velocity and friction
// terms); the feedback only corrects what the model misses. The model sits behind
// InverseDynamicsModel so that the rigid-body dynamics (RNEA) plug in where the per-joint
// model below is not enough.
#include <Eigen/Core>

namespace servoloop::control {

/// tau = ID(q, qd, qdd): the generalized force that produces acceleration qdd at (q, qd).
/// Implementations size their workspace at construction; inverse_dynamics() is noexcept and
/// allocation-free (it may use that workspace, hence not const).
class InverseDynamicsModel {
 public:
  virtual ~InverseDynamicsModel() = default;
  /// Number of joints (size of every vector below).
  virtual Eigen::Index dof() const noexcept = 0;
  /// q [rad|m], qd [rad/s|m/s], qdd [rad/s^2|m/s^2] in; tau_out [N m|N] out. Callers pass
  /// vectors of size dof() (feedforward() checks).
  virtual void inverse_dynamics(const Eigen::Ref<const Eigen::VectorXd>& q,
                                const Eigen::Ref<const Eigen::VectorXd>& qd,
                                const Eigen::Ref<const Eigen::VectorXd>& qdd,
                                Eigen::Ref<Eigen::VectorXd> tau_out) noexcept = 0;
};

/// Decoupled joints: tau_i = M_i qdd_i + b_i qd_i + c_i sign(qd_i) (sign(0) = 0), i.e. a
/// diagonal inertia, viscous and Coulomb friction; no gravity or coupling.
class PerJointModel final : public InverseDynamicsModel {
 public:
  /// inertia [kg m^2|kg], viscous [N m s/rad|N s/m], coulomb [N m|N]: equal sizes, finite,
  /// >= 0; throws ConfigError otherwise.
  PerJointModel(Eigen::VectorXd inertia, Eigen::VectorXd viscous, Eigen::VectorXd coulomb);

  Eigen::Index dof() const noexcept override { return inertia_.size(); }
  void inverse_dynamics(const Eigen::Ref<const Eigen::VectorXd>& q,
                        const Eigen::Ref<const Eigen::VectorXd>& qd,
                        const Eigen::Ref<const Eigen::VectorXd>& qdd,
                        Eigen::Ref<Eigen::VectorXd> tau_out) noexcept override;

  const Eigen::VectorXd& inertia() const noexcept { return inertia_; }
  const Eigen::VectorXd& viscous() const noexcept { return viscous_; }
  const Eigen::VectorXd& coulomb() const noexcept { return coulomb_; }

 private:
  Eigen::VectorXd inertia_, viscous_, coulomb_;
};

/// u_ff = ID(q_d, qd_d, qdd_d) for the desired trajectory, into u_out. False (u_out untouched)
/// when a size differs from model.dof(). noexcept and allocation-free.
bool feedforward(InverseDynamicsModel& model, const Eigen::Ref<const Eigen::VectorXd>& q_d,
                 const Eigen::Ref<const Eigen::VectorXd>& qd_d,
                 const Eigen::Ref<const Eigen::VectorXd>& qdd_d,
                 Eigen::Ref<Eigen::VectorXd> u_out) noexcept;

}  // namespace servoloop::control
