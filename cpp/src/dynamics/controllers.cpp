// Computed torque and gravity-compensated PD.
#include "servoloop/dynamics/controllers.hpp"

#include <cmath>
#include <string>
#include <utility>

#include "servoloop/core/error.hpp"

namespace servoloop::dynamics {
namespace detail {

void check_gains(const char* who, const char* name, const Eigen::VectorXd& gains, std::size_t n) {
  if (gains.size() != static_cast<Eigen::Index>(n)) {
    throw ConfigError(std::string(who) + ": " + name + " has " + std::to_string(gains.size()) +
                      " entries, expected one per joint (" + std::to_string(n) + ")");
  }
  for (Eigen::Index i = 0; i < gains.size(); ++i) {
    if (!(std::isfinite(gains[i]) && gains[i] >= 0.0)) {
      throw ConfigError(std::string(who) + ": " + name + "[" + std::to_string(i) + "] = " +
                        std::to_string(gains[i]) + " must be finite and >= 0");
    }
  }
}

bool valid_inputs(std::initializer_list<const VecRef*> inputs, Eigen::Index n) noexcept {
  for (const VecRef* v : inputs) {
    if (v->size() != n || !v->allFinite()) return false;
  }
  return true;
}

}  // namespace detail

ComputedTorque::ComputedTorque(Model model, Eigen::VectorXd kp, Eigen::VectorXd kd)
    : model_(std::move(model)), data_(model_), kp_(std::move(kp)), kd_(std::move(kd)) {
  detail::check_gains("ComputedTorque", "kp", kp_, model_.nv());
  detail::check_gains("ComputedTorque", "kd", kd_, model_.nv());
  qdd_ref_ = Eigen::VectorXd::Zero(kp_.size());
  tau_ = Eigen::VectorXd::Zero(kp_.size());
}

const Eigen::VectorXd& ComputedTorque::update(const VecRef& q, const VecRef& qd, const VecRef& q_d,
                                              const VecRef& qd_d, const VecRef& qdd_d) noexcept {
  ok_ = detail::valid_inputs({&q, &qd, &q_d, &qd_d, &qdd_d}, kp_.size());
  if (!ok_) {
    tau_.setZero();
    return tau_;
  }
  qdd_ref_ = qdd_d + kd_.cwiseProduct(qd_d - qd) + kp_.cwiseProduct(q_d - q);
  tau_ = rnea(model_, data_, q, qd, qdd_ref_);
  return tau_;
}

GravityPd::GravityPd(Model model, Eigen::VectorXd kp, Eigen::VectorXd kd)
    : model_(std::move(model)), data_(model_), kp_(std::move(kp)), kd_(std::move(kd)) {
  detail::check_gains("GravityPd", "kp", kp_, model_.nv());
  detail::check_gains("GravityPd", "kd", kd_, model_.nv());
  tau_ = Eigen::VectorXd::Zero(kp_.size());
}

const Eigen::VectorXd& GravityPd::update(const VecRef& q, const VecRef& qd, const VecRef& q_d,
                                         const VecRef& qd_d) noexcept {
  ok_ = detail::valid_inputs({&q, &qd, &q_d, &qd_d}, kp_.size());
  if (!ok_) {
    tau_.setZero();
    return tau_;
  }
  tau_ = gravity(model_, data_, q) + kp_.cwiseProduct(q_d - q) + kd_.cwiseProduct(qd_d - qd);
  return tau_;
}

}  // namespace servoloop::dynamics
