#pragma once
// State observers and estimators for the control loop. Sizes are fixed at construction and
// every workspace is preallocated, so predict/update/step are noexcept and allocation-free.
// A measurement or input with the wrong size or a NaN is rejected (counted, state unchanged).
#include <Eigen/Cholesky>
#include <cstdint>
#include <utility>

#include "servoloop/lti/riccati.hpp"
#include "servoloop/lti/types.hpp"

namespace servoloop::lti {

using VectorRef = Eigen::Ref<const Eigen::VectorXd>;

/// Discrete Luenberger observer in predictor form: x <- A x + B u + L (y - C x - D u).
class Luenberger {
 public:
  Luenberger(Matrix A, Matrix B, Matrix C, Matrix L, Vector x0 = {}, Matrix D = {});
  /// One sample: y [output units] measured at the current estimate's time, u the input applied.
  bool step(const VectorRef& u, const VectorRef& y) noexcept;
  const Vector& x() const noexcept { return x_; }
  const Matrix& L() const noexcept { return L_; }
  void reset(const Vector& x0);
  std::uint64_t rejected() const noexcept { return rejected_; }

 private:
  Matrix A_, B_, C_, D_, L_;
  Vector x_, innovation_, next_;
  std::uint64_t rejected_ = 0;
};

namespace detail {

/// The covariance arithmetic that the linear and extended Kalman filters share, so that an EKF
/// on a linear model performs exactly the operations of the KF.
class KalmanCore {
 public:
  KalmanCore(Vector x0, Matrix P0, Eigen::Index noutputs);
  /// P <- F P F' + Q.
  void propagate(const Matrix& F, const Matrix& Q) noexcept;
  /// Gain, state and Joseph-form covariance update for the innovation r = y - h(x) with
  /// measurement Jacobian H; false (nothing changed) if H P H' + R is not positive definite.
  bool correct(const Matrix& H, const Matrix& R, const Vector& innovation) noexcept;

  Vector x;
  Matrix P, K;
  Vector innovation, x_next;

 private:
  Matrix S_, PHt_, IKH_, tmp_nn_, tmp_np_, Kt_;
  Eigen::LLT<Matrix> llt_;
};

bool usable(const VectorRef& v, Eigen::Index n) noexcept;

}  // namespace detail

/// Linear Kalman filter for x[k+1] = A x + B u + w, y = C x + v, E[ww'] = Q, E[vv'] = R.
/// P0 is the prior covariance of x0 before the first update; update() uses the Joseph form.
class KalmanFilter {
 public:
  KalmanFilter(Matrix A, Matrix B, Matrix C, Matrix Q, Matrix R, Vector x0, Matrix P0);
  /// Time update with the applied input u.
  bool predict(const VectorRef& u) noexcept;
  /// Measurement update with y; K is the gain used.
  bool update(const VectorRef& y) noexcept;
  /// Restart from the prior (x0, P0) given at construction, centred on x0 (same size as x).
  void reset(const VectorRef& x0) noexcept;
  const Vector& x() const noexcept { return core_.x; }
  const Matrix& P() const noexcept { return core_.P; }
  const Matrix& K() const noexcept { return core_.K; }
  std::uint64_t rejected() const noexcept { return rejected_; }

 private:
  Matrix A_, B_, C_, Q_, R_;
  detail::KalmanCore core_;
  Matrix P0_;
  std::uint64_t rejected_ = 0;
};

/// Kalman filter with the constant steady-state filter gain M (dlqe gain="filter"):
/// predict x <- A x + B u, update x <- x + M (y - C x).
class SteadyStateKalmanFilter {
 public:
  SteadyStateKalmanFilter(Matrix A, Matrix B, Matrix C, Matrix M, Vector x0 = {});
  /// From noise covariances: process noise G w with E[ww'] = QN, measurement noise RN.
  static SteadyStateKalmanFilter from_noise(const Matrix& A, const Matrix& B, const Matrix& C,
                                            const Matrix& G, const Matrix& QN, const Matrix& RN,
                                            const Vector& x0 = {});
  bool predict(const VectorRef& u) noexcept;
  bool update(const VectorRef& y) noexcept;
  const Vector& x() const noexcept { return x_; }
  const Matrix& M() const noexcept { return M_; }
  std::uint64_t rejected() const noexcept { return rejected_; }

 private:
  Matrix A_, B_, C_, M_;
  Vector x_, innovation_, next_;
  std::uint64_t rejected_ = 0;
};

/// Gains of an alpha-beta(-gamma) tracker: x += alpha r, v += beta/dt r, a += gamma/(2 dt^2) r.
struct AlphaBetaParams {
  double dt_s = 0.001;  ///< sample period [s]
  double alpha = 0.5;
  double beta = 0.1;
  double gamma = 0.0;  ///< 0 gives the alpha-beta filter (no acceleration state)
};

/// Steady-state Kalman gains of the alpha-beta filter for white acceleration noise of standard
/// deviation accel_std [rad/s^2] per sample and an encoder of resolution q [rad] (quantization
/// noise q^2/12), by Kalata's closed form.
AlphaBetaParams alpha_beta_gains(double dt_s, double accel_std, double quantization_rad);
/// Alpha-beta-gamma gains for white jerk noise jerk_std [rad/s^3] per sample (from dlqe).
AlphaBetaParams alpha_beta_gamma_gains(double dt_s, double jerk_std, double quantization_rad);

/// Position/velocity(/acceleration) estimator for encoder-only joints.
class AlphaBetaFilter {
 public:
  explicit AlphaBetaFilter(const AlphaBetaParams& params, double position_rad = 0.0);
  /// One encoder sample [rad]; a NaN is rejected and the prediction kept.
  void step(double position_rad) noexcept;
  double position() const noexcept { return x_; }      ///< [rad]
  double velocity() const noexcept { return v_; }      ///< [rad/s]
  double acceleration() const noexcept { return a_; }  ///< [rad/s^2]
  void reset(double position_rad, double velocity_rad_s = 0.0) noexcept;
  const AlphaBetaParams& params() const noexcept { return p_; }
  std::uint64_t rejected() const noexcept { return rejected_; }

 private:
  AlphaBetaParams p_;
  double x_ = 0.0, v_ = 0.0, a_ = 0.0;
  std::uint64_t rejected_ = 0;
};

/// Load-torque observer for a joint J w' = tau - b w - tau_load, theta' = w, with tau_load
/// modelled as constant: a Luenberger observer on [theta, w, tau_load] discretized by zero-order
/// hold, all three observer poles at exp(-bandwidth dt).
class DisturbanceObserver {
 public:
  DisturbanceObserver(double inertia_kgm2, double damping_nms, double dt_s, double bandwidth_rad_s);
  /// One sample: commanded torque [N m] and measured position [rad].
  bool step(double torque_nm, double position_rad) noexcept;
  double position() const noexcept { return obs_.x()(0); }     ///< [rad]
  double velocity() const noexcept { return obs_.x()(1); }     ///< [rad/s]
  double load_torque() const noexcept { return obs_.x()(2); }  ///< [N m]
  const Luenberger& observer() const noexcept { return obs_; }

 private:
  static Luenberger make(double inertia_kgm2, double damping_nms, double dt_s, double bandwidth);
  Luenberger obs_;
  Eigen::Matrix<double, 1, 1> u_, y_;
};

/// Extended Kalman filter with a user model providing (all writing into preallocated outputs):
///   void f(const Vector& x, const Vector& u, Vector& x_next);  void F(x, u, Matrix& jac);
///   void h(const Vector& x, Vector& y);                         void H(x, Matrix& jac);
/// With f = A x + B u and h = C x it performs exactly the operations of KalmanFilter.
/// predict/update are noexcept when the model's functions are.
template <class Model>
class ExtendedKalmanFilter {
 public:
  /// ninputs: size of u given to predict(); Q is n x n, R is p x p.
  ExtendedKalmanFilter(Model model, Matrix Q, Matrix R, Vector x0, Matrix P0, Eigen::Index ninputs)
      : model_(std::move(model)),
        Q_(std::move(Q)),
        R_(std::move(R)),
        core_(std::move(x0), std::move(P0), R_.rows()),
        F_(Q_.rows(), Q_.rows()),
        H_(R_.rows(), Q_.rows()),
        yhat_(R_.rows()),
        u_(ninputs) {}

  bool predict(const VectorRef& u) noexcept(noexcept(std::declval<Model&>().f(
      std::declval<const Vector&>(), std::declval<const Vector&>(), std::declval<Vector&>()))) {
    if (!detail::usable(u, u_.size())) return reject();
    u_ = u;  // preallocated: the model sees a plain vector
    model_.F(core_.x, u_, F_);
    model_.f(core_.x, u_, core_.x_next);
    core_.x.swap(core_.x_next);
    core_.propagate(F_, Q_);
    return true;
  }

  bool update(const VectorRef& y) noexcept(noexcept(std::declval<Model&>().h(
      std::declval<const Vector&>(), std::declval<Vector&>()))) {
    if (!detail::usable(y, R_.rows())) return reject();
    model_.H(core_.x, H_);
    model_.h(core_.x, yhat_);
    core_.innovation = y - yhat_;
    return core_.correct(H_, R_, core_.innovation) || reject();
  }

  const Vector& x() const noexcept { return core_.x; }
  const Matrix& P() const noexcept { return core_.P; }
  const Matrix& K() const noexcept { return core_.K; }
  std::uint64_t rejected() const noexcept { return rejected_; }
  Model& model() noexcept { return model_; }

 private:
  bool reject() noexcept {
    ++rejected_;
    return false;
  }
  Model model_;
  Matrix Q_, R_;
  detail::KalmanCore core_;
  Matrix F_, H_;
  Vector yhat_, u_;
  std::uint64_t rejected_ = 0;
};

}  // namespace servoloop::lti
