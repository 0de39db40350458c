#include "servoloop/lti/place.hpp"

#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <random>

#include "servoloop/lti/analysis.hpp"

using namespace servoloop::lti;

namespace {

// Coefficients of det(sI - M) (from Eigen's eigenvalues of M) against those of the desired
// poles, relative to the size of each coefficient.
void expect_charpoly(const Matrix& M, const ComplexVector& poles, double tol) {
  const Vector got = poly(sorted_eigenvalues(M));
  const Vector want = poly(poles);
  ASSERT_EQ(got.size(), want.size());
  for (Eigen::Index i = 0; i < got.size(); ++i) {
    EXPECT_NEAR(got(i), want(i), tol * std::max(1.0, std::abs(want(i)))) << "coefficient " << i;
  }
}

ComplexVector cvec(std::initializer_list<Complex> v) {
  ComplexVector c(static_cast<Eigen::Index>(v.size()));
  Eigen::Index i = 0;
  for (const auto& z : v) c(i++) = z;
  return c;
}

}  // namespace

TEST(Place, PolyOfConjugatePairsIsReal) {
  const Vector c = poly(cvec({{-1, 2}, {-1, -2}, {-3, 0}}));
  // (s^2 + 2s + 5)(s + 3) = s^3 + 5 s^2 + 11 s + 15
  EXPECT_NEAR(c(1), 5, 1e-14);
  EXPECT_NEAR(c(2), 11, 1e-14);
  EXPECT_NEAR(c(3), 15, 1e-14);
  EXPECT_THROW(poly(cvec({{-1, 2}, {-3, 0}})), servoloop::ConfigError);
}

TEST(Place, AckerDoubleIntegratorClosedForm) {
  Matrix A(2, 2), B(2, 1);
  A << 0, 1, 0, 0;
  B << 0, 1;
  // Poles -2, -2 (repeated): s^2 + 4 s + 4 -> K = [4, 4].
  const Matrix K = acker(A, B, cvec({-2.0, -2.0}));
  EXPECT_NEAR(K(0, 0), 4.0, 1e-13);
  EXPECT_NEAR(K(0, 1), 4.0, 1e-13);
  EXPECT_THROW(acker(A, Matrix::Ones(2, 2), cvec({-1.0, -2.0})), servoloop::ConfigError);
}

TEST(Place, AckerRejectsUncontrollable) {
  Matrix A(2, 2), B(2, 1);
  A << 1, 0, 0, -1;
  B << 0, 1;
  try {
    acker(A, B, cvec({-1.0, -2.0}));
    FAIL() << "expected DesignError";
  } catch (const DesignError& e) {
    EXPECT_NE(std::string(e.what()).find("mode at 1"), std::string::npos) << e.what();
  }
}

TEST(Place, MultiInputRandomSystemsCharpoly) {
  std::mt19937 rng(7);
  std::normal_distribution<double> N01;
  for (int n : {3, 5, 8}) {
    for (int m : {2, 3}) {
      Matrix A(n, n), B(n, m);
      for (Eigen::Index i = 0; i < A.size(); ++i) A(i) = N01(rng);
      for (Eigen::Index i = 0; i < B.size(); ++i) B(i) = N01(rng);
      ComplexVector p(n);
      Eigen::Index k = 0;
      for (; k + 1 < n; k += 2) {
        p(k) = Complex(-1.0 - 0.5 * static_cast<double>(k), 1.0 + static_cast<double>(k));
        p(k + 1) = std::conj(p(k));
      }
      if (k < n) p(k) = -0.7;
      const Matrix K = place(A, B, p);
      expect_charpoly(A - B * K, p, 1e-8);
    }
  }
}

TEST(Place, RepeatedPolesUpToRankB) {
  // The discussion's linearized two-joint model: two double integrators, two inputs.
  Matrix A = Matrix::Zero(4, 4), B = Matrix::Zero(4, 2);
  A(0, 1) = 1;
  A(2, 3) = 1;
  B(1, 0) = 1;
  B(3, 1) = 1;
  const ComplexVector p = cvec({-2.0, -2.0, -3.0, -3.0});
  const Matrix K = place(A, B, p);
  expect_charpoly(A - B * K, p, 1e-10);
  // Three copies of one pole need three independent eigenvectors: impossible with two inputs.
  EXPECT_THROW(place(A, B, cvec({-2.0, -2.0, -2.0, -3.0})), DesignError);
}

TEST(Place, SingleInputMatchesAcker) {
  Matrix A(3, 3), B(3, 1);
  A << 0, 1, 0, 0, 0, 1, -1, -2, -3;
  B << 0, 0, 1;
  const ComplexVector p = cvec({{-1, 1}, {-1, -1}, -4.0});
  EXPECT_TRUE(place(A, B, p).isApprox(acker(A, B, p), 1e-9));
}
