#include "servoloop/lti/riccati.hpp"

#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>
#include <random>

#include "servoloop/lti/analysis.hpp"

using namespace servoloop::lti;

namespace {

const double kSqrt3 = std::sqrt(3.0);
const double kPhi = (1.0 + std::sqrt(5.0)) / 2.0;

Matrix random_matrix(std::mt19937& rng, Eigen::Index r, Eigen::Index c) {
  std::normal_distribution<double> N01;
  Matrix M(r, c);
  for (Eigen::Index i = 0; i < M.size(); ++i) M(i) = N01(rng);
  return M;
}

}  // namespace

TEST(Riccati, DoubleIntegratorLqrClosedForm) {
  Matrix A(2, 2), B(2, 1);
  A << 0, 1, 0, 0;
  B << 0, 1;
  const LqrResult r = lqr(A, B, Matrix::Identity(2, 2), Matrix::Identity(1, 1));
  EXPECT_NEAR(r.K(0, 0), 1.0, 1e-14);
  EXPECT_NEAR(r.K(0, 1), kSqrt3, 1e-14);
  EXPECT_NEAR(r.S(0, 0), kSqrt3, 1e-14);
  EXPECT_NEAR(r.S(0, 1), 1.0, 1e-14);
  EXPECT_NEAR(r.S(1, 1), kSqrt3, 1e-14);
  // Closed loop s^2 + sqrt(3) s + 1: poles -sqrt(3)/2 +- j/2.
  EXPECT_NEAR(r.E(0).real(), -kSqrt3 / 2, 1e-14);
  EXPECT_NEAR(std::abs(r.E(0).imag()), 0.5, 1e-14);
}

TEST(Riccati, ScalarDareIsTheGoldenRatio) {
  const Matrix one = Matrix::Ones(1, 1);
  const RiccatiSolution s = dare(one, one, one, one);
  EXPECT_NEAR(s.X(0, 0), kPhi, 1e-15);
  EXPECT_NEAR(s.G(0, 0), kPhi / (1 + kPhi), 1e-15);
}

TEST(Riccati, CrossTermEqualsReducedProblem) {
  std::mt19937 rng(3);
  const Matrix A = random_matrix(rng, 4, 4), B = random_matrix(rng, 4, 2);
  const Matrix N = 0.1 * random_matrix(rng, 4, 2);
  const Matrix Q = Matrix::Identity(4, 4), R = Matrix::Identity(2, 2);
  const RiccatiSolution s = care(A, B, Q, R, N);
  EXPECT_LT(care_residual(A, B, Q, R, N, s.X), 1e-10);
  const RiccatiSolution d = dare(0.5 * A, B, Q, R, N);
  EXPECT_LT(dare_residual(0.5 * A, B, Q, R, N, d.X), 1e-10);
}

TEST(Riccati, RandomSystemsUpTo20States) {
  std::mt19937 rng(42);
  for (int n : {2, 5, 10, 20}) {
    for (int m : {1, 3}) {
      const Matrix A = random_matrix(rng, n, n), B = random_matrix(rng, n, m);
      const Matrix Q = Matrix::Identity(n, n), R = Matrix::Identity(m, m);
      // Residual relative to the size of the terms it cancels (a backward-error measure).
      // Single-input 20-state random problems are badly conditioned (|X| up to 1e11); there the
      // relative residual is ~1e-10, still 10-50x below SciPy's on the same problems
      // (tests/python/test_lti.py compares the two directly).
      const RiccatiSolution c = care(A, B, Q, R);
      const double cterms = Q.norm() + 2 * (A.transpose() * c.X).norm() +
                            (c.X * B * B.transpose() * c.X).norm();
      EXPECT_LT(care_residual(A, B, Q, R, {}, c.X), 1e-8 * cterms) << "n=" << n << " m=" << m;
      for (const Complex& z : c.L) EXPECT_LT(z.real(), 0.0);
      const Matrix Ad = A / (0.5 * A.norm());
      const RiccatiSolution d = dare(Ad, B, Q, R);
      const double dterms = Q.norm() + 2 * (Ad.transpose() * d.X * Ad).norm() +
                            (Ad.transpose() * d.X * B * B.transpose() * d.X * Ad).norm();
      EXPECT_LT(dare_residual(Ad, B, Q, R, {}, d.X), 1e-8 * dterms) << "n=" << n << " m=" << m;
      for (const Complex& z : d.L) EXPECT_LT(std::abs(z), 1.0);
    }
  }
}

TEST(Riccati, SingularADare) {
  // A pure delay chain (A nilpotent, singular): doubling needs no inverse of A.
  Matrix A = Matrix::Zero(3, 3);
  A(0, 1) = 1;
  A(1, 2) = 1;
  Matrix B = Matrix::Zero(3, 1);
  B(2, 0) = 1;
  const RiccatiSolution d = dare(A, B, Matrix::Identity(3, 3), Matrix::Identity(1, 1));
  EXPECT_LT(dare_residual(A, B, Matrix::Identity(3, 3), Matrix::Identity(1, 1), {}, d.X), 1e-13);
}

TEST(Riccati, UnstabilizableNamesTheEigenvalue) {
  Matrix A(2, 2), B(2, 1);
  A << 1.5, 0, 0, -1;
  B << 0, 1;
  try {
    lqr(A, B, Matrix::Identity(2, 2), Matrix::Identity(1, 1));
    FAIL() << "expected DesignError";
  } catch (const DesignError& e) {
    EXPECT_NE(std::string(e.what()).find("1.5"), std::string::npos) << e.what();
  }
  Matrix Ad(2, 2);
  Ad << 1.25, 0, 0, 0.5;
  try {
    dlqr(Ad, B, Matrix::Identity(2, 2), Matrix::Identity(1, 1));
    FAIL() << "expected DesignError";
  } catch (const DesignError& e) {
    EXPECT_NE(std::string(e.what()).find("1.25"), std::string::npos) << e.what();
  }
  EXPECT_THROW(lqr(A, B, Matrix::Identity(2, 2), -Matrix::Identity(1, 1)), servoloop::ConfigError);
}

TEST(Riccati, LyapunovResiduals) {
  std::mt19937 rng(5);
  Matrix A = random_matrix(rng, 6, 6);
  A.diagonal().array() -= 4.0;
  const Matrix Q = Matrix::Identity(6, 6);
  const Matrix X = lyap(A, Q);
  EXPECT_LT((A * X + X * A.transpose() + Q).norm(), 1e-12 * X.norm());
  const Matrix Ad = A / (1.1 * sorted_eigenvalues(A).cwiseAbs().maxCoeff());
  const Matrix Y = dlyap(Ad, Q);
  EXPECT_LT((Ad * Y * Ad.transpose() - Y + Q).norm(), 1e-12 * Y.norm());
}

TEST(Riccati, LqeAndDlqeGains) {
  const Matrix one = Matrix::Ones(1, 1);
  // Random walk, unit noises: a-priori P = phi, filter gain M = P/(P+1) = 1/phi,
  // predictor gain L = A M = 1/phi as A = 1.
  const LqeResult f = dlqe(one, one, one, one, one, KalmanGain::kFilter);
  EXPECT_NEAR(f.P(0, 0), kPhi, 1e-15);
  EXPECT_NEAR(f.L(0, 0), 1.0 / kPhi, 1e-15);
  const LqeResult p = dlqe(0.5 * one, one, one, one, one);
  const LqeResult m = dlqe(0.5 * one, one, one, one, one, KalmanGain::kFilter);
  EXPECT_NEAR(p.L(0, 0), 0.5 * m.L(0, 0), 1e-15);
  // Continuous: x' = w, y = x + v, unit intensities: P = 1, L = 1.
  const LqeResult c = lqe(Matrix::Zero(1, 1), one, one, one, one);
  EXPECT_NEAR(c.P(0, 0), 1.0, 1e-14);
  EXPECT_NEAR(c.L(0, 0), 1.0, 1e-14);
}

// Every way a design fails is named as it was before the doubling became the first path: the
// stabilizability check (which now runs only after a failed or doubtful solve) and the Schur path
// (which now runs only when the doubling fails) still give their own reasons.
TEST(Riccati, FailuresNameTheirCauseWhicheverPathFindsThem) {
  const auto message = [](auto&& design) -> std::string {
    try {
      design();
    } catch (const DesignError& e) {
      return e.what();
    }
    return "no DesignError";
  };
  const Matrix I1 = Matrix::Identity(1, 1), I2 = Matrix::Identity(2, 2), Z2 = Matrix::Zero(2, 2);
  Matrix B(2, 1);
  B << 0, 1;
  Matrix oscillator(2, 2);
  oscillator << 0, 1, -1, 0;  // controllable, on the axis, unseen by Q = 0
  EXPECT_NE(message([&] { lqr(oscillator, B, Z2, I1); }).find("Hamiltonian has the eigenvalue 0-1j on the imaginary axis"),
            std::string::npos);
  Matrix rotation(2, 2);
  rotation << std::cos(0.3), -std::sin(0.3), std::sin(0.3), std::cos(0.3);
  EXPECT_NE(message([&] { dlqr(rotation, B, Z2, I1); }).find("closed-loop eigenvalue 0.955336-0.29552j is not stable"),
            std::string::npos);
  Matrix axis(2, 2);
  axis << 0, 0, 0, -1;  // uncontrollable mode at 0
  EXPECT_NE(message([&] { lqr(axis, B, I2, I1); }).find("not stabilizable: the mode at 0 is uncontrollable"),
            std::string::npos);
  Matrix guard(2, 2);
  guard << -1e-14, 0, 0, -1;  // stable, but inside the guard band of the axis
  EXPECT_NE(message([&] { lqr(guard, B, I2, I1); }).find("not stabilizable: the mode at -1e-14 is uncontrollable"),
            std::string::npos);
  Matrix circle(2, 2);
  circle << 1.0, 0, 0, 0.5;  // uncontrollable mode on the unit circle
  EXPECT_NE(message([&] { dlqr(circle, B, I2, I1); }).find("not stabilizable: the mode at 1 is uncontrollable"),
            std::string::npos);
}

// Whichever path found it, X spans the Hamiltonian's stable invariant subspace, as the Schur path defines it.
TEST(Riccati, TheSolutionSpansTheStableInvariantSubspace) {
  std::mt19937 rng(7);
  for (int n : {3, 8, 16}) {
    const Matrix A = random_matrix(rng, n, n), B = random_matrix(rng, n, 2);
    const Matrix Q = Matrix::Identity(n, n), R = Matrix::Identity(2, 2);
    const RiccatiSolution c = care(A, B, Q, R);
    // The stable invariant subspace of the Hamiltonian: [I; X] spans it, so H [I; X] = [I; X] (A - GX).
    const Matrix G = B * B.transpose();
    Matrix H(2 * n, 2 * n);
    H << A, -G, -Q, -A.transpose();
    Matrix basis(2 * n, n);
    basis << Matrix::Identity(n, n), c.X;
    const Matrix Ac = A - G * c.X;
    EXPECT_LT((H * basis - basis * Ac).norm(), 1e-9 * (1.0 + c.X.norm()) * H.norm()) << n;
    for (const Complex& z : c.L) EXPECT_LT(z.real(), 0.0);
  }
}
