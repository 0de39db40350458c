#include "servoloop/sim/robot_plant.hpp"

#include <cmath>
#include <string>
#include <utility>

#include "servoloop/core/error.hpp"
#include "servoloop/dynamics/algorithms.hpp"

namespace servoloop::sim {

namespace {

Eigen::VectorXd sized(const Eigen::VectorXd& v, Eigen::Index n, const char* what, bool allow_scalar) {
  if (v.size() == 0) return Eigen::VectorXd::Zero(n);
  if (allow_scalar && v.size() == 1) return Eigen::VectorXd::Constant(n, v[0]);
  if (v.size() != n) {
    throw ConfigError(std::string("robot plant: ") + what + " has " + std::to_string(v.size()) +
                      " values, the model has " + std::to_string(n) + " joints");
  }
  if (!v.allFinite()) throw ConfigError(std::string("robot plant: ") + what + " must be finite");
  return v;
}

}  // namespace

RobotPlant::RobotPlant(dynamics::Model model, const Eigen::VectorXd& viscous, const Eigen::VectorXd& q0)
    : model_(std::move(model)), data_(model_) {
  const auto n = static_cast<Eigen::Index>(model_.nv());
  if (n == 0) throw ConfigError("robot plant: the model has no moving joint");
  viscous_ = sized(viscous, n, "viscous", true);
  if ((viscous_.array() < 0.0).any()) throw ConfigError("robot plant: viscous must be >= 0");
  q_ = sized(q0, n, "initial position", false);
  qd_ = Eigen::VectorXd::Zero(n);
  tau_ = Eigen::VectorXd::Zero(n);
  net_ = Eigen::VectorXd::Zero(n);
}

void RobotPlant::set_torque(std::size_t i, double torque) noexcept {
  if (i >= size()) return;
  tau_[static_cast<Eigen::Index>(i)] = std::isnan(torque) ? 0.0 : torque;
}

void RobotPlant::step(double dt_s) noexcept {
  net_ = tau_ - viscous_.cwiseProduct(qd_);
  const Eigen::VectorXd& qdd = dynamics::aba(model_, data_, q_, qd_, net_);
  // Semi-implicit Euler: the new velocity moves the position (stable for the stiff PD loops the
  // drives close around it, like DcMotor).
  qd_ += dt_s * qdd;
  q_ += dt_s * qd_;
}

void RobotPlant::reset(const Eigen::VectorXd& q) noexcept {
  if (q.size() != q_.size()) return;
  q_ = q;
  qd_.setZero();
  tau_.setZero();
}

}  // namespace servoloop::sim
