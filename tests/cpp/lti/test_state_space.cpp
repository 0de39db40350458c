#include "servoloop/lti/state_space.hpp"

#include <gtest/gtest.h>

#include <Eigen/Dense>

#include "servoloop/lti/analysis.hpp"

using namespace servoloop::lti;

namespace {

Matrix mat(Eigen::Index r, Eigen::Index c, std::initializer_list<double> v) {
  Matrix M(r, c);
  auto it = v.begin();
  for (Eigen::Index i = 0; i < r; ++i)
    for (Eigen::Index j = 0; j < c; ++j) M(i, j) = *it++;
  return M;
}

}  // namespace

TEST(StateSpace, DefaultsAndShapeErrors) {
  const StateSpace s(mat(2, 2, {0, 1, -2, -3}), mat(2, 1, {0, 1}));
  EXPECT_TRUE(s.C.isIdentity());
  EXPECT_EQ(s.D.rows(), 2);
  EXPECT_EQ(s.D.cols(), 1);
  EXPECT_FALSE(s.is_discrete());
  EXPECT_THROW(StateSpace(mat(2, 2, {0, 1, 2, 3}), mat(3, 1, {0, 1, 2})), servoloop::ConfigError);
  EXPECT_THROW(StateSpace(mat(2, 2, {0, 1, 2, 3}), mat(2, 1, {0, 1}), {}, {}, -0.1),
               servoloop::ConfigError);
}

TEST(StateSpace, PolesAndStabilityMargin) {
  const StateSpace s(mat(2, 2, {0, 1, -2, -3}), mat(2, 1, {0, 1}));  // poles -1, -2
  const ComplexVector p = poles(s);
  EXPECT_NEAR(p(0).real(), -2.0, 1e-12);
  EXPECT_NEAR(p(1).real(), -1.0, 1e-12);
  EXPECT_TRUE(is_stable(s));
  EXPECT_TRUE(is_stable(s, 0.9));
  EXPECT_FALSE(is_stable(s, 1.0));
  const StateSpace z(mat(1, 1, {0.95}), mat(1, 1, {1}), {}, {}, 0.01);
  EXPECT_TRUE(is_stable(z));
  EXPECT_FALSE(is_stable(z, 0.1));
}

// Problem 1 of the discussion: asymptotically stable -> A nonsingular -> x = 0 only.
TEST(StateSpace, StableSystemHasOnlyTheOrigin) {
  const StateSpace s(mat(2, 2, {0, 1, -2, -3}), mat(2, 1, {0, 1}));
  const Equilibrium e = equilibrium(s, Vector::Zero(1));
  EXPECT_TRUE(e.exists);
  EXPECT_EQ(e.nullspace.cols(), 0);
  EXPECT_LT(e.x.norm(), 1e-15);
}

// A singular (double integrator): every position is at rest, so the nullspace is span(e1).
TEST(StateSpace, SingularAHasANullspaceOfEquilibria) {
  const StateSpace s(mat(2, 2, {0, 1, 0, 0}), mat(2, 1, {0, 1}));
  const Equilibrium e = equilibrium(s, Vector::Zero(1));
  ASSERT_EQ(e.nullspace.cols(), 1);
  EXPECT_NEAR(std::abs(e.nullspace(0, 0)), 1.0, 1e-14);
  EXPECT_NEAR(e.nullspace(1, 0), 0.0, 1e-14);
  // A constant force never lets the double integrator rest.
  EXPECT_FALSE(equilibrium(s, Vector::Ones(1)).exists);
}

// Problem 3: x_d = [1, 0] is not an equilibrium of the mass-spring-damper (A x_d != 0), so
// u = K (x_d - x) leaves an error; the feedforward u_ff = 2 removes it.
TEST(StateSpace, SteadyStateErrorAndFeedforward) {
  const StateSpace s(mat(2, 2, {0, 1, -2, -3}), mat(2, 1, {0, 1}));
  const Matrix K = mat(1, 2, {4, 1});
  Vector xd(2);
  xd << 1, 0;
  const SetpointResponse r = setpoint_response(s, K, xd);
  // Closed form: x1 = k1 / (2 + k1) = 4/6, x2 = 0.
  EXPECT_NEAR(r.x_ss(0), 4.0 / 6.0, 1e-14);
  EXPECT_NEAR(r.x_ss(1), 0.0, 1e-14);
  EXPECT_NEAR(r.error(0), 2.0 / 6.0, 1e-14);
  const Vector uff = feedforward(s, xd);
  EXPECT_NEAR(uff(0), 2.0, 1e-14);
  // With u = u_ff + K (x_d - x), x_d is at rest: A x_d + B (u_ff + 0) = 0.
  EXPECT_LT((s.A * xd + s.B * uff).norm(), 1e-14);
  // A velocity setpoint cannot be held: x2 = 1 makes x1 grow whatever u is.
  Vector xv(2);
  xv << 0, 1;
  EXPECT_THROW(feedforward(s, xv), DesignError);
}
