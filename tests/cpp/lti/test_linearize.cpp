#include "servoloop/lti/linearize.hpp"

#include <gtest/gtest.h>

#include <cmath>

#include "servoloop/lti/analysis.hpp"

using namespace servoloop::lti;

namespace {

// The discussion's two-joint robot: tau = M(theta) theta'', M = diag(m theta1^2, m theta2^2),
// state [theta1, theta1', theta2, theta2'].
struct TwoJoint {
  double m = 1.0;
  template <class X, class U>
  auto operator()(const X& x, const U& u) const {
    using S = typename X::Scalar;
    Eigen::Matrix<S, Eigen::Dynamic, 1> f(4);
    f(0) = x(1);
    f(1) = u(0) / (m * x(0) * x(0));
    f(2) = x(3);
    f(3) = u(1) / (m * x(2) * x(2));
    return f;
  }
};

}  // namespace

TEST(Linearize, TwoJointAtThetaOneIsADoubleIntegratorPair) {
  Vector x0(4), u0(2);
  x0 << 1, 0, 1, 0;
  u0 << 0, 0;
  const Linearization lin = linearize(TwoJoint{}, x0, u0);
  Matrix A = Matrix::Zero(4, 4), B = Matrix::Zero(4, 2);
  A(0, 1) = 1;
  A(2, 3) = 1;
  B(1, 0) = 1;
  B(3, 1) = 1;
  EXPECT_EQ(lin.A, A);  // exact: derivatives are propagated, not differenced
  EXPECT_EQ(lin.B, B);
  EXPECT_EQ(lin.f0, Vector::Zero(4));
  EXPECT_TRUE(is_controllable(lin.A, lin.B));
}

TEST(Linearize, TwoJointAwayFromRestMatchesTheHandJacobian) {
  const double m = 2.5;
  Vector x0(4), u0(2);
  x0 << 0.7, 0.3, 1.9, -0.2;
  u0 << 0.4, -1.1;
  const Linearization lin = linearize(TwoJoint{m}, x0, u0);
  // df2/dx1 = -2 u1 / (m x1^3), df2/du1 = 1 / (m x1^2) (and the same for joint 2).
  EXPECT_NEAR(lin.A(1, 0), -2 * u0(0) / (m * std::pow(x0(0), 3)), 1e-15);
  EXPECT_NEAR(lin.A(3, 2), -2 * u0(1) / (m * std::pow(x0(2), 3)), 1e-15);
  EXPECT_NEAR(lin.B(1, 0), 1 / (m * x0(0) * x0(0)), 1e-15);
  EXPECT_NEAR(lin.B(3, 1), 1 / (m * x0(2) * x0(2)), 1e-15);
  EXPECT_NEAR(lin.f0(1), u0(0) / (m * x0(0) * x0(0)), 1e-15);
}

TEST(Linearize, PendulumWithTranscendentals) {
  auto pendulum = [](const auto& x, const auto& u) {
    using std::sin;
    using S = typename std::decay_t<decltype(x)>::Scalar;
    Eigen::Matrix<S, Eigen::Dynamic, 1> f(2);
    f(0) = x(1);
    f(1) = -9.81 * sin(x(0)) - 0.1 * x(1) + u(0);
    return f;
  };
  Vector x0(2), u0(1);
  x0 << 0.3, 0;
  u0 << 0;
  const Linearization lin = linearize(pendulum, x0, u0);
  EXPECT_NEAR(lin.A(1, 0), -9.81 * std::cos(0.3), 1e-15);
  EXPECT_NEAR(lin.A(1, 1), -0.1, 1e-16);
  EXPECT_NEAR(lin.f0(1), -9.81 * std::sin(0.3), 1e-15);
}

TEST(Linearize, WrongOutputSizeIsAnError) {
  auto bad = [](const auto& x, const auto&) { return x.head(1).eval(); };
  EXPECT_THROW(linearize(bad, Vector::Zero(2), Vector::Zero(1)), servoloop::ConfigError);
}
