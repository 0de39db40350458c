#include "servoloop/lti/observers.hpp"

#include <gtest/gtest.h>

#include <cmath>

#include "alloc_counter.hpp"
#include "servoloop/lti/discretize.hpp"

using namespace servoloop::lti;
using servoloop::test::AllocationGuard;

namespace {

// Forbids heap use twice over: Eigen's runtime check (aborts) and the process-wide counter.
class NoMalloc {
 public:
  NoMalloc() { Eigen::internal::set_is_malloc_allowed(false); }
  ~NoMalloc() { Eigen::internal::set_is_malloc_allowed(true); }
  std::uint64_t count() const { return guard_.count(); }

 private:
  AllocationGuard guard_;
};

const Matrix kOne = Matrix::Ones(1, 1);

struct LinearModel {
  Matrix A, B, C;
  void f(const Vector& x, const Vector& u, Vector& out) const noexcept {
    out.noalias() = A * x;
    out.noalias() += B * u;
  }
  void F(const Vector&, const Vector&, Matrix& J) const noexcept { J = A; }
  void h(const Vector& x, Vector& y) const noexcept { y.noalias() = C * x; }
  void H(const Vector&, Matrix& J) const noexcept { J = C; }
};

}  // namespace

TEST(Observers, EigenNoMallocCheckIsLive) {
  EXPECT_DEATH(
      {
        Eigen::internal::set_is_malloc_allowed(false);
        Matrix M(8, 8);
        M.setZero();
      },
      "heap allocation is forbidden");
}

// Random walk x+ = x + w, y = x + v, Q = R = 1, P0 = 1: gains are ratios of Fibonacci numbers.
TEST(Observers, ScalarKalmanGainsAreFibonacciRatios) {
  KalmanFilter kf(kOne, kOne, kOne, kOne, kOne, Vector::Zero(1), kOne);
  const double expected[] = {1.0 / 2, 3.0 / 5, 8.0 / 13, 21.0 / 34, 55.0 / 89};
  const Vector y = Vector::Constant(1, 1.0), u = Vector::Zero(1);
  for (double k : expected) {
    ASSERT_TRUE(kf.update(y));
    EXPECT_NEAR(kf.K()(0, 0), k, 1e-15);
    EXPECT_NEAR(kf.P()(0, 0), k, 1e-15);  // P+ = K R for this model
    kf.predict(u);
  }
  // The gains converge to the steady-state filter gain of dlqe: 1/phi.
  const LqeResult ss = dlqe(kOne, kOne, kOne, kOne, kOne, KalmanGain::kFilter);
  for (int i = 0; i < 40; ++i) {
    kf.update(y);
    kf.predict(u);
  }
  EXPECT_NEAR(kf.K()(0, 0), ss.L(0, 0), 1e-14);
}

TEST(Observers, KalmanStepsAreAllocationFree) {
  const double T = 0.01;
  Matrix A(2, 2), B(2, 1), C(1, 2);
  A << 1, T, 0, 1;
  B << T * T / 2, T;
  C << 1, 0;
  KalmanFilter kf(A, B, C, 1e-4 * Matrix::Identity(2, 2), 1e-2 * kOne, Vector::Zero(2),
                  Matrix::Identity(2, 2));
  Vector u = Vector::Constant(1, 0.5), y = Vector::Constant(1, 0.1);
  Vector bad = Vector::Constant(1, std::nan(""));
  {
    NoMalloc g;
    for (int k = 0; k < 100; ++k) {
      kf.update(y);
      kf.predict(u);
    }
    kf.update(bad);
    EXPECT_EQ(g.count(), 0u);
  }
  EXPECT_EQ(kf.rejected(), 1u);
}

TEST(Observers, ExtendedKalmanOnALinearModelIsExactlyTheKalmanFilter) {
  const double T = 0.02;
  Matrix A(2, 2), B(2, 1), C(1, 2);
  A << 1, T, -0.3 * T, 1 - 0.1 * T;
  B << 0, T;
  C << 1, 0;
  const Matrix Q = 1e-3 * Matrix::Identity(2, 2), R = 0.05 * kOne;
  Vector x0(2);
  x0 << 0.2, -0.1;
  const Matrix P0 = 0.5 * Matrix::Identity(2, 2);
  KalmanFilter kf(A, B, C, Q, R, x0, P0);
  ExtendedKalmanFilter<LinearModel> ekf(LinearModel{A, B, C}, Q, R, x0, P0, 1);
  Vector u(1), y(1);
  NoMalloc g;
  for (int k = 0; k < 50; ++k) {
    y(0) = std::sin(0.1 * k);
    u(0) = std::cos(0.07 * k);
    kf.update(y);
    ekf.update(y);
    kf.predict(u);
    ekf.predict(u);
  }
  EXPECT_EQ(g.count(), 0u);
  EXPECT_EQ(kf.x(), ekf.x());
  EXPECT_EQ(kf.P(), ekf.P());
  EXPECT_EQ(kf.K(), ekf.K());
}

TEST(Observers, SteadyStateKalmanFromDlqe) {
  SteadyStateKalmanFilter f =
      SteadyStateKalmanFilter::from_noise(kOne, kOne, kOne, kOne, kOne, kOne, Vector::Zero(1));
  EXPECT_NEAR(f.M()(0, 0), 2.0 / (1.0 + std::sqrt(5.0)), 1e-15);
  const Vector y = Vector::Constant(1, 2.0), u = Vector::Zero(1);
  NoMalloc g;
  for (int k = 0; k < 60; ++k) {
    f.update(y);
    f.predict(u);
  }
  EXPECT_EQ(g.count(), 0u);
  EXPECT_NEAR(f.x()(0), 2.0, 1e-12);
}

TEST(Observers, LuenbergerConvergesAndRejectsBadSizes) {
  Matrix A(2, 2), B(2, 1), C(1, 2), L(2, 1);
  A << 1, 0.1, 0, 1;
  B << 0.005, 0.1;
  C << 1, 0;
  L << 1.0, 2.5;  // eig(A - L C) = 0.5 +- 0j ... stable
  Luenberger obs(A, B, C, L);
  Vector x(2);
  x << 1.0, -0.5;
  const Vector u = Vector::Constant(1, 0.3), wrong = Vector::Zero(2);
  Matrix ys(1, 200);  // the plant's outputs, simulated before the allocation-free section
  for (int k = 0; k < 200; ++k) {
    ys.col(k) = C * x;
    x = A * x + B * u;
  }
  NoMalloc g;
  for (int k = 0; k < 200; ++k) obs.step(u, ys.col(k));
  obs.step(u, wrong);  // wrong size: counted, ignored
  EXPECT_EQ(g.count(), 0u);
  EXPECT_LT((obs.x() - x).norm(), 1e-9);
  EXPECT_EQ(obs.rejected(), 1u);
}

// Kalata's closed form equals the steady-state Kalman filter of the discrete white-noise
// acceleration model (G = [T^2/2, T]) with quantization noise q^2/12.
TEST(Observers, AlphaBetaGainsAreTheSteadyStateKalmanGains) {
  const double T = 0.001, sa = 50.0, q = 2 * M_PI / 4096;
  const AlphaBetaParams p = alpha_beta_gains(T, sa, q);
  Matrix A(2, 2), G(2, 1), C(1, 2);
  A << 1, T, 0, 1;
  G << T * T / 2, T;
  C << 1, 0;
  const Matrix M =
      dlqe(A, G, C, Matrix::Constant(1, 1, sa * sa), Matrix::Constant(1, 1, q * q / 12),
           KalmanGain::kFilter)
          .L;
  EXPECT_NEAR(p.alpha, M(0, 0), 1e-10);
  EXPECT_NEAR(p.beta, M(1, 0) * T, 1e-10);
}

TEST(Observers, AlphaBetaTracksARampWithoutLag) {
  const double T = 0.001;
  AlphaBetaFilter f(alpha_beta_gains(T, 20.0, 1e-4));
  AllocationGuard g;
  for (int k = 0; k < 20000; ++k) f.step(3.0 * T * k);  // 3 rad/s
  EXPECT_EQ(g.count(), 0u);
  EXPECT_NEAR(f.velocity(), 3.0, 1e-9);
  AlphaBetaFilter f3(alpha_beta_gamma_gains(T, 1000.0, 1e-4));
  for (int k = 0; k < 20000; ++k) f3.step(0.5 * 4.0 * (T * k) * (T * k));  // 4 rad/s^2
  EXPECT_NEAR(f3.acceleration(), 4.0, 1e-6);
  f3.step(std::nan(""));
  EXPECT_EQ(f3.rejected(), 1u);
}

TEST(Observers, DisturbanceObserverFindsTheLoadTorque) {
  const double J = 0.02, b = 0.01, T = 0.001, load = 0.35;
  DisturbanceObserver dob(J, b, T, 60.0);
  // The plant with its load, discretized exactly (zero-order hold on both torques).
  Matrix A(2, 2), B(2, 2);
  A << 0, 1, 0, -b / J;
  B << 0, 0, 1 / J, -1 / J;
  const StateSpace plant = c2d(StateSpace(A, B), T);
  Vector x = Vector::Zero(2), u(2);
  for (int k = 0; k < 3000; ++k) {
    const double tau = 0.5 * std::sin(2.0 * k * T);
    dob.step(tau, x(0));
    u << tau, load;
    x = plant.A * x + plant.B * u;
  }
  EXPECT_NEAR(dob.load_torque(), load, 1e-6);
  EXPECT_NEAR(dob.velocity(), x(1), 1e-6);
  NoMalloc g;
  for (int k = 0; k < 10; ++k) dob.step(0.1, x(0));
  EXPECT_EQ(g.count(), 0u);
}
