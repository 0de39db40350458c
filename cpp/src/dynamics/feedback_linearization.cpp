// u = g(x)^-1 (v - f(x)) through an SVD of g(x): its singular values are both the guard and
// the inverse.
#include "servoloop/dynamics/feedback_linearization.hpp"

#include <cmath>
#include <limits>
#include <string>
#include <utility>

#include "servoloop/core/error.hpp"

namespace servoloop::dynamics {
namespace {

[[noreturn]] void fail(const std::string& why) { throw ConfigError("FeedbackLinearization: " + why); }

}  // namespace

FeedbackLinearization::FeedbackLinearization(Eigen::Index state_dim, Eigen::Index input_dim,
                                             Drift f, InputMap g, FeedbackLinearizationParams params)
    : n_(state_dim), m_(input_dim), f_(std::move(f)), g_(std::move(g)), params_(std::move(params)) {
  if (n_ < 1 || m_ < 1) fail("state_dim and input_dim must be >= 1");
  if (!f_ || !g_) fail("needs both the drift f(x) and the input map g(x)");
  if (!(std::isfinite(params_.min_singular_value) && params_.min_singular_value >= 0.0)) {
    fail("min_singular_value must be finite and >= 0");
  }
  if (!(std::isfinite(params_.max_condition) && params_.max_condition >= 1.0)) {
    fail("max_condition must be finite and >= 1");
  }
  if (params_.u_max.size() != 0) {
    if (params_.u_max.size() != m_) fail("u_max needs input_dim entries (or none for no bound)");
    if (!(params_.u_max.array() > 0.0).all()) fail("u_max entries must be > 0");
  }
  f_x_ = Eigen::VectorXd::Zero(m_);
  rhs_ = Eigen::VectorXd::Zero(m_);
  u_ = Eigen::VectorXd::Zero(m_);
  g_x_ = Eigen::MatrixXd::Zero(m_, m_);
  svd_ = Eigen::JacobiSVD<Eigen::MatrixXd>(m_, m_, Eigen::ComputeFullU | Eigen::ComputeFullV);
}

const Eigen::VectorXd& FeedbackLinearization::update(const Eigen::Ref<const Eigen::VectorXd>& x,
                                                     const Eigen::Ref<const Eigen::VectorXd>& v) noexcept {
  u_.setZero();
  if (x.size() != n_ || v.size() != m_ || !x.allFinite() || !v.allFinite()) {
    status_ = LinearizationStatus::kBadInput;
    return u_;
  }
  f_(x, f_x_);
  g_(x, g_x_);
  if (!f_x_.allFinite()) {
    status_ = LinearizationStatus::kBadInput;
    return u_;
  }
  sigma_min_ = 0.0;
  condition_ = std::numeric_limits<double>::infinity();
  if (!g_x_.allFinite()) {
    status_ = LinearizationStatus::kSingular;
    return u_;
  }
  svd_.compute(g_x_);
  const auto& sigma = svd_.singularValues();  // descending
  sigma_min_ = sigma[m_ - 1];
  if (sigma_min_ > 0.0) condition_ = sigma[0] / sigma_min_;
  if (sigma_min_ <= params_.min_singular_value || !(condition_ <= params_.max_condition)) {
    status_ = LinearizationStatus::kSingular;
    return u_;
  }
  // u = V S^-1 U^T (v - f)
  u_ = v - f_x_;  // u_ doubles as scratch: a product with an expression operand would allocate
  rhs_.noalias() = svd_.matrixU().transpose() * u_;
  rhs_.array() /= sigma.array();
  u_.noalias() = svd_.matrixV() * rhs_;
  status_ = LinearizationStatus::kOk;
  if (params_.u_max.size() != 0 && (u_.cwiseAbs().array() > params_.u_max.array()).any()) {
    u_ = u_.cwiseMax(-params_.u_max).cwiseMin(params_.u_max);
    status_ = LinearizationStatus::kSaturated;
  }
  return u_;
}

}  // namespace servoloop::dynamics
