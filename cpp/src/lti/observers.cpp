#include "servoloop/lti/observers.hpp"

#include <Eigen/Dense>
#include <cmath>

#include "lti/checks.hpp"
#include "servoloop/lti/discretize.hpp"
#include "servoloop/lti/place.hpp"

namespace servoloop::lti {

namespace detail {

bool usable(const VectorRef& v, Eigen::Index n) noexcept {
  return v.size() == n && v.allFinite();
}

KalmanCore::KalmanCore(Vector x0, Matrix P0, Eigen::Index noutputs)
    : x(std::move(x0)),
      P(std::move(P0)),
      K(Matrix::Zero(x.size(), noutputs)),
      innovation(noutputs),
      x_next(x.size()),
      S_(noutputs, noutputs),
      PHt_(x.size(), noutputs),
      IKH_(x.size(), x.size()),
      tmp_nn_(x.size(), x.size()),
      tmp_np_(x.size(), noutputs),
      Kt_(noutputs, x.size()),
      llt_(noutputs) {}

void KalmanCore::propagate(const Matrix& F, const Matrix& Q) noexcept {
  tmp_nn_.noalias() = F * P;
  P.noalias() = tmp_nn_ * F.transpose();
  P += Q;
}

bool KalmanCore::correct(const Matrix& H, const Matrix& R, const Vector& r) noexcept {
  PHt_.noalias() = P * H.transpose();
  S_.noalias() = H * PHt_;
  S_ += R;
  llt_.compute(S_);
  if (llt_.info() != Eigen::Success) return false;
  // K = P H' S^-1, computed as the solution of S K' = H P (S symmetric).
  Kt_ = PHt_.transpose();
  llt_.solveInPlace(Kt_);
  K = Kt_.transpose();
  x.noalias() += K * r;
  // Joseph form (I - K H) P (I - K H)' + K R K': stays symmetric positive semidefinite for any K.
  IKH_.setIdentity();
  IKH_.noalias() -= K * H;
  tmp_nn_.noalias() = IKH_ * P;
  P.noalias() = tmp_nn_ * IKH_.transpose();
  tmp_np_.noalias() = K * R;
  P.noalias() += tmp_np_ * K.transpose();
  return true;
}

}  // namespace detail

namespace {

void require_observer_shapes(const Matrix& A, const Matrix& B, const Matrix& C) {
  detail::require_square(A, "A");
  detail::require_rows(B, A.rows(), "B", "A");
  detail::require_cols(C, A.rows(), "C", "A");
  detail::require_finite(A, "A");
  detail::require_finite(B, "B");
  detail::require_finite(C, "C");
}

Vector state_or_zero(Vector x0, Eigen::Index n) {
  if (x0.size() == 0) return Vector::Zero(n);
  detail::require_size(x0, n, "x0", "A");
  return x0;
}

}  // namespace

Luenberger::Luenberger(Matrix A, Matrix B, Matrix C, Matrix L, Vector x0, Matrix D)
    : A_(std::move(A)), B_(std::move(B)), C_(std::move(C)), D_(std::move(D)), L_(std::move(L)) {
  require_observer_shapes(A_, B_, C_);
  if (D_.size() == 0) D_ = Matrix::Zero(C_.rows(), B_.cols());
  detail::require_shape(D_, C_.rows(), B_.cols(), "D");
  detail::require_shape(L_, A_.rows(), C_.rows(), "L");
  x_ = state_or_zero(std::move(x0), A_.rows());
  innovation_.resize(C_.rows());
  next_.resize(A_.rows());
}

bool Luenberger::step(const VectorRef& u, const VectorRef& y) noexcept {
  if (!detail::usable(u, B_.cols()) || !detail::usable(y, C_.rows())) {
    ++rejected_;
    return false;
  }
  innovation_ = y;
  innovation_.noalias() -= C_ * x_;
  innovation_.noalias() -= D_ * u;
  next_.noalias() = A_ * x_;
  next_.noalias() += B_ * u;
  next_.noalias() += L_ * innovation_;
  x_.swap(next_);
  return true;
}

void Luenberger::reset(const Vector& x0) {
  detail::require_size(x0, A_.rows(), "x0", "A");
  x_ = x0;
}

KalmanFilter::KalmanFilter(Matrix A, Matrix B, Matrix C, Matrix Q, Matrix R, Vector x0, Matrix P0)
    : A_(std::move(A)),
      B_(std::move(B)),
      C_(std::move(C)),
      Q_(std::move(Q)),
      R_(std::move(R)),
      core_((require_observer_shapes(A_, B_, C_), state_or_zero(std::move(x0), A_.rows())),
            std::move(P0), C_.rows()) {
  detail::require_symmetric(Q_, "Q");
  detail::require_shape(Q_, A_.rows(), A_.rows(), "Q");
  detail::require_symmetric(R_, "R");
  detail::require_shape(R_, C_.rows(), C_.rows(), "R");
  detail::require_symmetric(core_.P, "P0");
  detail::require_shape(core_.P, A_.rows(), A_.rows(), "P0");
  P0_ = core_.P;
}

void KalmanFilter::reset(const VectorRef& x0) noexcept {
  if (!detail::usable(x0, A_.rows())) {
    ++rejected_;
    return;
  }
  core_.x = x0;
  core_.P = P0_;
}

bool KalmanFilter::predict(const VectorRef& u) noexcept {
  if (!detail::usable(u, B_.cols())) {
    ++rejected_;
    return false;
  }
  core_.x_next.noalias() = A_ * core_.x;
  core_.x_next.noalias() += B_ * u;
  core_.x.swap(core_.x_next);
  core_.propagate(A_, Q_);
  return true;
}

bool KalmanFilter::update(const VectorRef& y) noexcept {
  if (!detail::usable(y, C_.rows())) {
    ++rejected_;
    return false;
  }
  core_.innovation = y;
  core_.innovation.noalias() -= C_ * core_.x;
  if (core_.correct(C_, R_, core_.innovation)) return true;
  ++rejected_;
  return false;
}

SteadyStateKalmanFilter::SteadyStateKalmanFilter(Matrix A, Matrix B, Matrix C, Matrix M, Vector x0)
    : A_(std::move(A)), B_(std::move(B)), C_(std::move(C)), M_(std::move(M)) {
  require_observer_shapes(A_, B_, C_);
  detail::require_shape(M_, A_.rows(), C_.rows(), "M");
  x_ = state_or_zero(std::move(x0), A_.rows());
  innovation_.resize(C_.rows());
  next_.resize(A_.rows());
}

SteadyStateKalmanFilter SteadyStateKalmanFilter::from_noise(const Matrix& A, const Matrix& B,
                                                            const Matrix& C, const Matrix& G,
                                                            const Matrix& QN, const Matrix& RN,
                                                            const Vector& x0) {
  const LqeResult r = dlqe(A, G, C, QN, RN, KalmanGain::kFilter);
  return SteadyStateKalmanFilter(A, B, C, r.L, x0);
}

bool SteadyStateKalmanFilter::predict(const VectorRef& u) noexcept {
  if (!detail::usable(u, B_.cols())) {
    ++rejected_;
    return false;
  }
  next_.noalias() = A_ * x_;
  next_.noalias() += B_ * u;
  x_.swap(next_);
  return true;
}

bool SteadyStateKalmanFilter::update(const VectorRef& y) noexcept {
  if (!detail::usable(y, C_.rows())) {
    ++rejected_;
    return false;
  }
  innovation_ = y;
  innovation_.noalias() -= C_ * x_;
  x_.noalias() += M_ * innovation_;
  return true;
}

namespace {

void require_tracker_inputs(double dt_s, double noise_std, double quantization_rad) {
  if (!(dt_s > 0.0) || !(noise_std > 0.0) || !(quantization_rad > 0.0)) {
    throw ConfigError("alpha_beta gains: dt_s, the process noise std and the quantization step "
                      "must all be positive");
  }
}

}  // namespace

AlphaBetaParams alpha_beta_gains(double dt_s, double accel_std, double quantization_rad) {
  require_tracker_inputs(dt_s, accel_std, quantization_rad);
  const double sigma_v = quantization_rad / std::sqrt(12.0);
  const double lambda = accel_std * dt_s * dt_s / sigma_v;  // Kalata's tracking index
  const double r = (4.0 + lambda - std::sqrt(8.0 * lambda + lambda * lambda)) / 4.0;
  AlphaBetaParams p;
  p.dt_s = dt_s;
  p.alpha = 1.0 - r * r;
  p.beta = 2.0 * (2.0 - p.alpha) - 4.0 * std::sqrt(1.0 - p.alpha);
  p.gamma = 0.0;
  return p;
}

AlphaBetaParams alpha_beta_gamma_gains(double dt_s, double jerk_std, double quantization_rad) {
  require_tracker_inputs(dt_s, jerk_std, quantization_rad);
  const double T = dt_s;
  Matrix A(3, 3);
  A << 1, T, T * T / 2, 0, 1, T, 0, 0, 1;
  Matrix G(3, 1);
  G << T * T * T / 6, T * T / 2, T;
  Matrix C(1, 3);
  C << 1, 0, 0;
  const Matrix QN = Matrix::Constant(1, 1, jerk_std * jerk_std);
  const Matrix RN = Matrix::Constant(1, 1, quantization_rad * quantization_rad / 12.0);
  const Matrix M = dlqe(A, G, C, QN, RN, KalmanGain::kFilter).L;
  return AlphaBetaParams{dt_s, M(0, 0), M(1, 0) * T, M(2, 0) * 2.0 * T * T};
}

AlphaBetaFilter::AlphaBetaFilter(const AlphaBetaParams& params, double position_rad)
    : p_(params), x_(position_rad) {
  if (!(p_.dt_s > 0.0) || !std::isfinite(p_.alpha) || !std::isfinite(p_.beta) ||
      !std::isfinite(p_.gamma)) {
    throw ConfigError("AlphaBetaFilter: dt_s must be positive and the gains finite");
  }
}

void AlphaBetaFilter::step(double z) noexcept {
  const double T = p_.dt_s;
  const double xp = x_ + v_ * T + 0.5 * a_ * T * T;
  const double vp = v_ + a_ * T;
  if (!std::isfinite(z)) {
    ++rejected_;
    x_ = xp;
    v_ = vp;
    return;
  }
  const double r = z - xp;
  x_ = xp + p_.alpha * r;
  v_ = vp + p_.beta / T * r;
  a_ += p_.gamma / (2.0 * T * T) * r;
}

void AlphaBetaFilter::reset(double position_rad, double velocity_rad_s) noexcept {
  x_ = position_rad;
  v_ = velocity_rad_s;
  a_ = 0.0;
}

Luenberger DisturbanceObserver::make(double J, double b, double dt_s, double bandwidth) {
  if (!(J > 0.0) || !(b >= 0.0) || !(dt_s > 0.0) || !(bandwidth > 0.0)) {
    throw ConfigError("DisturbanceObserver: inertia, dt and bandwidth must be positive, damping >= 0");
  }
  Matrix A(3, 3);
  A << 0, 1, 0, 0, -b / J, -1.0 / J, 0, 0, 0;
  Matrix B(3, 1);
  B << 0, 1.0 / J, 0;
  Matrix C(1, 3);
  C << 1, 0, 0;
  const StateSpace d = c2d(StateSpace(A, B, C), dt_s);
  const ComplexVector poles = ComplexVector::Constant(3, std::exp(-bandwidth * dt_s));
  // Observer gain by duality: eig(Ad' - Cd' L') = poles.
  const Matrix L = acker(d.A.transpose(), d.C.transpose(), poles).transpose();
  return Luenberger(d.A, d.B, d.C, L);
}

DisturbanceObserver::DisturbanceObserver(double inertia_kgm2, double damping_nms, double dt_s,
                                         double bandwidth_rad_s)
    : obs_(make(inertia_kgm2, damping_nms, dt_s, bandwidth_rad_s)) {}

bool DisturbanceObserver::step(double torque_nm, double position_rad) noexcept {
  u_(0) = torque_nm;
  y_(0) = position_rad;
  return obs_.step(u_, y_);
}

}  // namespace servoloop::lti
