// Per-joint inverse dynamics and the feedforward call.
#include "servoloop/control/feedforward.hpp"

#include <cmath>
#include <string>
#include <utility>

#include "checks.hpp"

namespace servoloop::control {
namespace {

void require_nonnegative(const char* field, const Eigen::VectorXd& v, Eigen::Index n) {
  if (v.size() != n) {
    throw ConfigError(std::string("PerJointModel: ") + field + " has " +
                      std::to_string(v.size()) + " entries, expected one per joint (" +
                      std::to_string(n) + ", the size of inertia)");
  }
  for (Eigen::Index i = 0; i < n; ++i) {
    if (!(std::isfinite(v[i]) && v[i] >= 0.0)) {
      detail::fail("PerJointModel", std::string(field) + "[" + std::to_string(i) + "]", v[i],
                   "must be finite and >= 0");
    }
  }
}

}  // namespace

PerJointModel::PerJointModel(Eigen::VectorXd inertia, Eigen::VectorXd viscous,
                             Eigen::VectorXd coulomb)
    : inertia_(std::move(inertia)), viscous_(std::move(viscous)), coulomb_(std::move(coulomb)) {
  const Eigen::Index n = inertia_.size();
  if (n == 0) throw ConfigError("PerJointModel: needs at least one joint (inertia is empty)");
  require_nonnegative("inertia", inertia_, n);
  require_nonnegative("viscous", viscous_, n);
  require_nonnegative("coulomb", coulomb_, n);
}

void PerJointModel::inverse_dynamics(const Eigen::Ref<const Eigen::VectorXd>& /*q*/,
                                     const Eigen::Ref<const Eigen::VectorXd>& qd,
                                     const Eigen::Ref<const Eigen::VectorXd>& qdd,
                                     Eigen::Ref<Eigen::VectorXd> tau_out) noexcept {
  tau_out = (inertia_.array() * qdd.array() + viscous_.array() * qd.array() +
             coulomb_.array() * qd.array().sign())
                .matrix();
}

bool feedforward(InverseDynamicsModel& model, const Eigen::Ref<const Eigen::VectorXd>& q_d,
                 const Eigen::Ref<const Eigen::VectorXd>& qd_d,
                 const Eigen::Ref<const Eigen::VectorXd>& qdd_d,
                 Eigen::Ref<Eigen::VectorXd> u_out) noexcept {
  const Eigen::Index n = model.dof();
  if (q_d.size() != n || qd_d.size() != n || qdd_d.size() != n || u_out.size() != n) return false;
  model.inverse_dynamics(q_d, qd_d, qdd_d, u_out);
  return true;
}

}  // namespace servoloop::control
