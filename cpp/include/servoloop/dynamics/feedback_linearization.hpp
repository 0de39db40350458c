#pragma once
// Control-affine feedback linearization (the control discussion's section 4.2): for a system
// whose controlled derivatives obey y' = f(x) + g(x) u (y in R^m, g square m x m), the input
// u = g(x)^-1 (v - f(x)) makes y' = v. Near a singular g(x) that inverse would be unbounded,
// so a guard on its singular values replaces u by zero and reports kSingular.
#include <functional>

#include <Eigen/Core>
#include <Eigen/SVD>

namespace servoloop::dynamics {

/// Outcome of one FeedbackLinearization::update().
enum class LinearizationStatus {
  kOk,         ///< u = g^-1 (v - f)
  kSaturated,  ///< u = g^-1 (v - f), clipped to +-u_max
  kSingular,   ///< g(x) non-finite, smallest singular value or condition out of bounds: u = 0
  kBadInput,   ///< wrong size or non-finite x, v or f(x): u = 0
};

struct FeedbackLinearizationParams {
  double min_singular_value = 1e-9;  ///< smallest accepted sigma_min(g) [units of g]
  double max_condition = 1e9;        ///< largest accepted sigma_max / sigma_min [-]
  Eigen::VectorXd u_max;             ///< |u_i| <= u_max_i [units of u]; empty = unbounded
};

class FeedbackLinearization {
 public:
  /// f(x) -> f_out (size m). Called in update(): must not throw; allocation-free for RT use.
  using Drift = std::function<void(const Eigen::Ref<const Eigen::VectorXd>& x, Eigen::Ref<Eigen::VectorXd> f_out)>;
  /// g(x) -> g_out (m x m). Same rules as Drift.
  using InputMap = std::function<void(const Eigen::Ref<const Eigen::VectorXd>& x, Eigen::Ref<Eigen::MatrixXd> g_out)>;

  /// state_dim n = size of x, input_dim m = size of u and v. ConfigError on sizes < 1, missing
  /// callables, thresholds not finite and > 0 (min_singular_value may be 0), or u_max not of
  /// size m with entries > 0.
  FeedbackLinearization(Eigen::Index state_dim, Eigen::Index input_dim, Drift f, InputMap g,
                        FeedbackLinearizationParams params = {});

  /// u for state x and the desired derivative v. noexcept; allocation-free when f and g are.
  const Eigen::VectorXd& update(const Eigen::Ref<const Eigen::VectorXd>& x,
                                const Eigen::Ref<const Eigen::VectorXd>& v) noexcept;

  LinearizationStatus status() const noexcept { return status_; }
  /// sigma_min(g(x)) of the last update [units of g] (0 when g was not finite).
  double smallest_singular_value() const noexcept { return sigma_min_; }
  /// sigma_max / sigma_min of the last update [-] (infinite when singular).
  double condition() const noexcept { return condition_; }

 private:
  Eigen::Index n_, m_;
  Drift f_;
  InputMap g_;
  FeedbackLinearizationParams params_;
  Eigen::VectorXd f_x_, rhs_, u_;
  Eigen::MatrixXd g_x_;
  Eigen::JacobiSVD<Eigen::MatrixXd> svd_;
  LinearizationStatus status_ = LinearizationStatus::kOk;
  double sigma_min_ = 0.0, condition_ = 0.0;
};

}  // namespace servoloop::dynamics
