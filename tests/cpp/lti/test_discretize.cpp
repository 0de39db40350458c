#include "servoloop/lti/discretize.hpp"

#include <gtest/gtest.h>

#include <cmath>

using namespace servoloop::lti;

namespace {

StateSpace double_integrator() {
  Matrix A(2, 2), B(2, 1), C(1, 2);
  A << 0, 1, 0, 0;
  B << 0, 1;
  C << 1, 0;
  return StateSpace(A, B, C);
}

}  // namespace

TEST(Discretize, ZohDoubleIntegratorClosedForm) {
  const double T = 0.1;
  const StateSpace d = c2d(double_integrator(), T);
  ASSERT_TRUE(d.is_discrete());
  EXPECT_DOUBLE_EQ(*d.dt, T);
  EXPECT_NEAR(d.A(0, 1), T, 1e-16);
  EXPECT_NEAR(d.A(0, 0), 1.0, 1e-16);
  EXPECT_NEAR(d.B(0, 0), T * T / 2, 1e-17);
  EXPECT_NEAR(d.B(1, 0), T, 1e-16);
}

TEST(Discretize, ScalarRulesClosedForm) {
  const double a = -2.0, T = 0.05;
  const StateSpace s(Matrix::Constant(1, 1, a), Matrix::Ones(1, 1));
  EXPECT_NEAR(c2d(s, T, C2dMethod::kZoh).A(0, 0), std::exp(a * T), 1e-15);
  EXPECT_NEAR(c2d(s, T, C2dMethod::kTustin).A(0, 0), (1 + a * T / 2) / (1 - a * T / 2), 1e-15);
  EXPECT_NEAR(c2d(s, T, C2dMethod::kEuler).A(0, 0), 1 + a * T, 1e-15);
  EXPECT_NEAR(c2d(s, T, C2dMethod::kBackwardDiff).A(0, 0), 1 / (1 - a * T), 1e-15);
  // Prewarping at w: the transform step becomes 2 tan(w T / 2) / w.
  const double w = 10.0, h = 2 * std::tan(w * T / 2) / w;
  EXPECT_NEAR(c2d(s, T, C2dMethod::kTustin, w).A(0, 0), (1 + a * h / 2) / (1 - a * h / 2), 1e-15);
  EXPECT_THROW(c2d(s, T, C2dMethod::kZoh, w), servoloop::ConfigError);
  EXPECT_THROW(parse_c2d_method("magic"), servoloop::ConfigError);
  EXPECT_EQ(parse_c2d_method("bilinear"), C2dMethod::kTustin);
}

TEST(Discretize, FohOfAnIntegratorIsTheTrapezoidalRule) {
  // FOH integrates the linear interpolation of u exactly: H(z) = T/2 (z + 1)/(z - 1), i.e.
  // Ad = 1, Bd = T, Cd = 1, Dd = T/2.
  const StateSpace s(Matrix::Zero(1, 1), Matrix::Ones(1, 1));
  const double T = 0.5;
  const StateSpace d = c2d(s, T, C2dMethod::kFoh);
  EXPECT_NEAR(d.A(0, 0), 1.0, 1e-16);
  EXPECT_NEAR(d.B(0, 0), T, 1e-16);
  EXPECT_NEAR(d.D(0, 0), T / 2, 1e-16);
}

TEST(Discretize, VanLoanDoubleIntegratorClosedForm) {
  const double T = 0.2, q = 3.0;
  Matrix Qc = Matrix::Zero(2, 2);
  Qc(1, 1) = q;  // white acceleration of intensity q
  const DiscreteNoise n = van_loan(double_integrator().A, Qc, T);
  EXPECT_NEAR(n.Qd(0, 0), q * T * T * T / 3, 1e-15);
  EXPECT_NEAR(n.Qd(0, 1), q * T * T / 2, 1e-15);
  EXPECT_NEAR(n.Qd(1, 1), q * T, 1e-15);
  EXPECT_NEAR(n.Ad(0, 1), T, 1e-15);
}
