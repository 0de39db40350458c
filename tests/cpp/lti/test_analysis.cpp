#include "servoloop/lti/analysis.hpp"

#include <gtest/gtest.h>

#include <Eigen/Dense>

using namespace servoloop::lti;

TEST(Analysis, CtrbObsvLayout) {
  Matrix A(2, 2), B(2, 1), C(1, 2);
  A << 0, 1, 0, 0;
  B << 0, 1;
  C << 1, 0;
  Matrix Q(2, 2);
  Q << 0, 1, 1, 0;
  EXPECT_TRUE(ctrb(A, B).isApprox(Q));
  EXPECT_TRUE(obsv(A, C).isApprox(Matrix::Identity(2, 2)));
}

// Diagonal A = diag(1..12), b = ones: distinct eigenvalues and every entry of b nonzero, so the
// pair is controllable (PBH). The Kalman matrix is a Vandermonde matrix with columns up to
// 12^11 ~ 7e11; its numerical rank (NumPy's rule) is below 12. The staircase gets it right.
TEST(Analysis, DiagonalTwelveStatesIsControllable) {
  const Eigen::Index n = 12;
  Matrix A = Matrix::Zero(n, n);
  for (Eigen::Index i = 0; i < n; ++i) A(i, i) = static_cast<double>(i + 1);
  const Matrix B = Matrix::Ones(n, 1);
  Eigen::JacobiSVD<Matrix> svd(ctrb(A, B));
  const auto sv = svd.singularValues();
  const double tol = sv(0) * static_cast<double>(n) * Eigen::NumTraits<double>::epsilon();
  Eigen::Index kalman_rank = 0;
  for (Eigen::Index i = 0; i < sv.size(); ++i) kalman_rank += sv(i) > tol;
  EXPECT_LT(kalman_rank, n) << "the Kalman-matrix rank no longer fails here";
  EXPECT_TRUE(is_controllable(A, B));
  EXPECT_EQ(uncontrollable_modes(A, B).size(), 0);
  for (Eigen::Index i = 0; i < n; ++i) EXPECT_GT(pbh_margin(A, B, A(i, i)), 1e-3);
}

TEST(Analysis, UncontrollableModesWithMultiplicity) {
  // Two identical decoupled integrators driven by one input: one copy of 0 is unreachable,
  // plus an unreachable stable mode at -3.
  Matrix A = Matrix::Zero(3, 3);
  A(2, 2) = -3;
  Matrix B(3, 1);
  B << 1, 1, 0;
  const ComplexVector u = uncontrollable_modes(A, B);
  ASSERT_EQ(u.size(), 2);
  EXPECT_NEAR(u(0).real(), -3.0, 1e-12);
  EXPECT_NEAR(std::abs(u(1)), 0.0, 1e-12);
  EXPECT_FALSE(is_controllable(A, B));
  EXPECT_FALSE(is_stabilizable(A, B));
  EXPECT_NEAR(pbh_margin(A, B, 0.0), 0.0, 1e-15);
  // Removing the shared integrator leaves only the stable hidden mode: stabilizable.
  A(1, 1) = -1;
  EXPECT_TRUE(is_stabilizable(A, B));
  EXPECT_FALSE(is_controllable(A, B));
}

TEST(Analysis, ObservabilityByDuality) {
  Matrix A(2, 2), C(1, 2);
  A << -1, 0, 0, 2;
  C << 1, 0;  // the unstable mode 2 is invisible
  EXPECT_FALSE(is_observable(A, C));
  EXPECT_FALSE(is_detectable(A, C));
  const ComplexVector u = unobservable_modes(A, C);
  ASSERT_EQ(u.size(), 1);
  EXPECT_NEAR(u(0).real(), 2.0, 1e-14);
  A(1, 1) = 0.5;  // discrete: |0.5| < 1 hidden mode is fine
  EXPECT_TRUE(is_detectable(A, C, true));
  EXPECT_FALSE(is_detectable(A, C, false));
}

// Discussion Problem 2: rank(B) = n makes any A controllable.
TEST(Analysis, FullRankBControlsAnything) {
  Matrix A = Matrix::Random(4, 4);
  Matrix B = Matrix::Random(4, 4) + 4.0 * Matrix::Identity(4, 4);
  EXPECT_TRUE(is_controllable(A, B));
}
