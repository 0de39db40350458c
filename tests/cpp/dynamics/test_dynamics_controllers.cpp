// Computed torque, gravity-PD, feedback linearization (incl. the discussion's singular robot),
// the feedforward interface and the control::Controller adapters.
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <random>

#include <Eigen/Dense>

#include "arms.hpp"
#include "servoloop/core/error.hpp"
#include "servoloop/dynamics/feedback_linearization.hpp"
#include "servoloop/dynamics/joint_controllers.hpp"
#include "servoloop/dynamics/rigid_body_dynamics.hpp"

namespace {

using namespace servoloop::dynamics;
using Vec = Eigen::VectorXd;

Model mixed6() { return Model::from_urdf_file(std::string(SERVOLOOP_TEST_DATA) + "/urdf/mixed6.urdf"); }

Vec random(std::mt19937& rng, Eigen::Index n, double scale) {
  std::uniform_real_distribution<double> u(-scale, scale);
  Vec v(n);
  for (auto& x : v) x = u(rng);
  return v;
}

TEST(ComputedTorque, ForwardDynamicsReproducesTheCommandedAcceleration) {
  const Model model = mixed6();
  const Vec kp = Vec::Constant(6, 100.0), kd = Vec::Constant(6, 20.0);
  ComputedTorque ct(model, kp, kd);
  Data data(model);
  std::mt19937 rng(3);
  for (int trial = 0; trial < 10; ++trial) {
    const Vec q = random(rng, 6, 1.5), qd = random(rng, 6, 2.0), q_d = random(rng, 6, 1.5);
    const Vec qd_d = random(rng, 6, 2.0), qdd_d = random(rng, 6, 5.0);
    const Vec tau = ct.update(q, qd, q_d, qd_d, qdd_d);
    ASSERT_TRUE(ct.ok());
    const Vec expected = qdd_d + kd.cwiseProduct(qd_d - qd) + kp.cwiseProduct(q_d - q);
    EXPECT_LT((aba(model, data, q, qd, tau) - expected).cwiseAbs().maxCoeff(), 1e-9 * expected.cwiseAbs().maxCoeff());
  }
}

TEST(ComputedTorque, ClosedLoopErrorDecaysWithTheChosenPoles) {
  // Kp = w^2, Kd = 2 w (critically damped, w = 10 rad/s): from e(0) = e0, e'(0) = 0 the error is
  // e0 (1 + w t) exp(-w t). Integrate the plant with aba (RK4, 0.5 ms) and compare at t = 0.3 s.
  const test::PlanarArm arm;
  const Model model = arm.model();
  const double w = 10.0;
  ComputedTorque ct(model, Vec::Constant(2, w * w), Vec::Constant(2, 2 * w));
  Data data(model);
  const Vec q_d = Eigen::Vector2d(0.5, -0.3), zero = Vec::Zero(2);
  Vec q = q_d + Eigen::Vector2d(0.2, -0.1), qd = zero;
  const Vec e0 = q_d - q;
  const double dt = 5e-4;
  const int steps = 600;
  auto accel = [&](const Vec& qq, const Vec& vv) {
    const Vec tau = ct.update(qq, vv, q_d, zero, zero);
    return Vec(aba(model, data, qq, vv, tau));
  };
  for (int k = 0; k < steps; ++k) {
    const Vec a1 = accel(q, qd);
    const Vec a2 = accel(q + 0.5 * dt * qd, qd + 0.5 * dt * a1);
    const Vec a3 = accel(q + 0.5 * dt * (qd + 0.5 * dt * a1), qd + 0.5 * dt * a2);
    const Vec a4 = accel(q + dt * (qd + 0.5 * dt * a2), qd + dt * a3);
    q += dt * qd + dt * dt / 6.0 * (a1 + a2 + a3);
    qd += dt / 6.0 * (a1 + 2 * a2 + 2 * a3 + a4);
  }
  const double t = dt * steps;
  const Vec expected = e0 * (1 + w * t) * std::exp(-w * t);
  EXPECT_LT(((q_d - q) - expected).cwiseAbs().maxCoeff(), 1e-6) << (q_d - q).transpose() << " vs " << expected.transpose();
}

TEST(ComputedTorque, BadInputGivesZeroTorque) {
  const Model model = mixed6();
  ComputedTorque ct(model, Vec::Constant(6, 1.0), Vec::Constant(6, 1.0));
  Vec q = Vec::Zero(6);
  q[2] = NAN;
  EXPECT_TRUE(ct.update(q, Vec::Zero(6), Vec::Zero(6), Vec::Zero(6), Vec::Zero(6)).isZero());
  EXPECT_FALSE(ct.ok());
  EXPECT_TRUE(ct.update(Vec::Zero(5), Vec::Zero(6), Vec::Zero(6), Vec::Zero(6), Vec::Zero(6)).isZero());
  EXPECT_FALSE(ct.ok());
  EXPECT_THROW(ComputedTorque(model, Vec::Constant(5, 1.0), Vec::Constant(6, 1.0)), servoloop::ConfigError);
  EXPECT_THROW(ComputedTorque(model, Vec::Constant(6, -1.0), Vec::Constant(6, 1.0)), servoloop::ConfigError);
}

TEST(GravityPd, HoldsStillAtTheSetpointAndPullsTowardsIt) {
  const Model model = mixed6();
  GravityPd pd(model, Vec::Constant(6, 50.0), Vec::Constant(6, 5.0));
  Data data(model);
  std::mt19937 rng(5);
  const Vec q = random(rng, 6, 1.0), zero = Vec::Zero(6);
  const Vec tau = pd.update(q, zero, q, zero);
  EXPECT_LT(aba(model, data, q, zero, tau).cwiseAbs().maxCoeff(), 1e-9);
  const Vec offset = Vec::Constant(6, 0.1);
  EXPECT_TRUE((pd.update(q, zero, q + offset, zero) - tau).isApprox(50.0 * offset, 1e-12));
}

TEST(Feedforward, RigidBodyDynamicsPlugsIntoTheControlToolkit) {
  const Model model = mixed6();
  RigidBodyDynamics id(model);
  Data data(model);
  std::mt19937 rng(9);
  const Vec q = random(rng, 6, 1.0), qd = random(rng, 6, 1.0), qdd = random(rng, 6, 1.0);
  Vec u(6);
  ASSERT_TRUE(servoloop::control::feedforward(id, q, qd, qdd, u));
  EXPECT_EQ(u, rnea(model, data, q, qd, qdd));
  // u_ff = M qdd + C qd + g, assembled from the separate algorithms.
  const Vec assembled = crba(model, data, q) * qdd + coriolis_matrix(model, data, q, qd) * qd + gravity(model, data, q);
  EXPECT_LT((u - assembled).cwiseAbs().maxCoeff(), 1e-11);
}

// The discussion's two-joint robot: M(theta) = diag(m th1^2, m th2^2), y'' = g(x) u with
// g = M^-1, x = (th1, th1', th2, th2'). Singular where a joint angle is zero.
FeedbackLinearization two_joint(double m, FeedbackLinearizationParams p = {}) {
  return FeedbackLinearization(
      4, 2, [](const auto&, auto f) { f.setZero(); },
      [m](const auto& x, auto g) {
        g.setZero();
        g(0, 0) = 1.0 / (m * x[0] * x[0]);
        g(1, 1) = 1.0 / (m * x[2] * x[2]);
      },
      std::move(p));
}

TEST(FeedbackLinearization, TwoJointRobotAwayFromTheSingularity) {
  auto fl = two_joint(2.0);
  const Eigen::Vector4d x(1.0, 0.3, 2.0, -0.1);
  const Eigen::Vector2d v(0.5, -1.0);
  const Vec u = fl.update(x, v);
  EXPECT_EQ(fl.status(), LinearizationStatus::kOk);
  EXPECT_NEAR(u[0], 2.0 * 1.0 * 0.5, 1e-14);   // u = M v
  EXPECT_NEAR(u[1], 2.0 * 4.0 * -1.0, 1e-14);
  EXPECT_NEAR(fl.condition(), 4.0, 1e-12);
}

TEST(FeedbackLinearization, TwoJointRobotAtThetaZeroGivesZeroTorqueNotNaN) {
  auto fl = two_joint(2.0);
  const Vec u = fl.update(Eigen::Vector4d(0.0, 0.0, 1.0, 0.0), Eigen::Vector2d(1.0, 1.0));
  EXPECT_EQ(fl.status(), LinearizationStatus::kSingular);
  EXPECT_TRUE(u.isZero());
  // Close to zero the condition number (th2/th1)^2 crosses max_condition = 1e9 at th1 ~ 3e-5.
  fl.update(Eigen::Vector4d(1e-5, 0.0, 1.0, 0.0), Eigen::Vector2d(1.0, 1.0));
  EXPECT_EQ(fl.status(), LinearizationStatus::kSingular);
  const Vec u_near = fl.update(Eigen::Vector4d(1e-4, 0.0, 1.0, 0.0), Eigen::Vector2d(1.0, 1.0));
  EXPECT_EQ(fl.status(), LinearizationStatus::kOk);
  EXPECT_NEAR(u_near[0], 2.0 * 1e-8, 1e-20);
}

TEST(FeedbackLinearization, SaturatesAndRejectsBadInput) {
  FeedbackLinearizationParams p;
  p.u_max = Eigen::Vector2d(1.0, 1.0);
  auto fl = two_joint(2.0, p);
  const Vec u = fl.update(Eigen::Vector4d(1.0, 0.0, 2.0, 0.0), Eigen::Vector2d(0.25, -1.0));
  EXPECT_EQ(fl.status(), LinearizationStatus::kSaturated);
  EXPECT_EQ(u, Eigen::Vector2d(0.5, -1.0));
  fl.update(Eigen::Vector4d(1.0, NAN, 2.0, 0.0), Eigen::Vector2d(0.25, -1.0));
  EXPECT_EQ(fl.status(), LinearizationStatus::kBadInput);
  fl.update(Eigen::Vector3d(1.0, 0.0, 2.0), Eigen::Vector2d(0.25, -1.0));
  EXPECT_EQ(fl.status(), LinearizationStatus::kBadInput);
  FeedbackLinearizationParams bad;
  bad.u_max = Eigen::Vector3d::Ones();
  EXPECT_THROW(two_joint(1.0, bad), servoloop::ConfigError);
}

TEST(FeedbackLinearization, ManipulatorFormEqualsComputedTorque) {
  // qdd = f + g u with f = -M^-1 (C qd + g), g = M^-1: u = g^-1 (v - f) is rnea(q, qd, v).
  const Model model = mixed6();
  Data data(model);
  const auto n = static_cast<Eigen::Index>(model.nv());
  FeedbackLinearization fl(
      2 * n, n,
      [&](const auto& x, auto f) {
        f = -crba(model, data, x.head(n)).llt().solve(nonlinear_effects(model, data, x.head(n), x.tail(n)));
      },
      [&](const auto& x, auto g) { g = crba(model, data, x.head(n)).inverse(); });
  std::mt19937 rng(11);
  const Vec x = random(rng, 2 * n, 1.0), v = random(rng, n, 3.0);
  const Vec u = fl.update(x, v);
  ASSERT_EQ(fl.status(), LinearizationStatus::kOk);
  EXPECT_LT((u - rnea(model, data, x.head(n), x.tail(n), v)).cwiseAbs().maxCoeff(), 1e-9);
}

TEST(JointControllers, ComputedTorqueAdapterCommandsClippedTorque) {
  const test::PlanarArm arm;
  const Model model = arm.model();
  ComputedTorqueController c(model, Vec::Constant(2, 100.0), Vec::Constant(2, 20.0), Eigen::Vector2d(1e3, 5.0));
  ASSERT_EQ(c.size(), 2u);
  std::array<servoloop::JointState, 2> states{};
  states[0].position_rad = 0.3;
  states[1].velocity_rad_s = -0.4;
  std::array<servoloop::Setpoint, 2> sp{};
  sp[0].position_rad = 0.5;
  sp[1].acceleration_rad_s2 = 2.0;
  sp[0].torque_ff_nm = 0.25;
  std::array<servoloop::JointCommand, 2> cmd{};
  c.update(states, sp, cmd);
  ComputedTorque law(model, Vec::Constant(2, 100.0), Vec::Constant(2, 20.0));
  const Vec tau = law.update(Eigen::Vector2d(0.3, 0.0), Eigen::Vector2d(0.0, -0.4), Eigen::Vector2d(0.5, 0.0),
                             Eigen::Vector2d::Zero(), Eigen::Vector2d(0.0, 2.0));
  EXPECT_DOUBLE_EQ(cmd[0].torque_nm, tau[0] + 0.25);
  EXPECT_DOUBLE_EQ(cmd[1].torque_nm, std::clamp(tau[1], -5.0, 5.0));
  ASSERT_GT(std::abs(tau[1]), 5.0);  // the limit above was exercised
  EXPECT_EQ(cmd[0].kp_nm_per_rad, 0.0);
  EXPECT_EQ(cmd[0].kd_nm_s_per_rad, 0.0);
  states[1].position_rad = NAN;
  c.update(states, sp, cmd);
  EXPECT_EQ(cmd[0].torque_nm, 0.0);
  EXPECT_EQ(cmd[1].torque_nm, 0.0);
  EXPECT_THROW(ComputedTorqueController(model, Vec::Ones(2), Vec::Ones(2), Eigen::Vector2d(1.0, 0.0)),
               servoloop::ConfigError);
}

TEST(JointControllers, GravityPdAdapterHoldsTheArm) {
  const test::PlanarArm arm;
  const Model model = arm.model();
  GravityPdController c(model, Vec::Constant(2, 30.0), Vec::Constant(2, 3.0), Vec::Constant(2, INFINITY));
  std::array<servoloop::JointState, 2> states{};
  states[0].position_rad = 0.7;
  std::array<servoloop::Setpoint, 2> sp{};
  sp[0].position_rad = 0.7;
  std::array<servoloop::JointCommand, 2> cmd{};
  c.update(states, sp, cmd);
  Data data(model);
  const Vec g = gravity(model, data, Eigen::Vector2d(0.7, 0.0));
  EXPECT_DOUBLE_EQ(cmd[0].torque_nm, g[0]);
  EXPECT_DOUBLE_EQ(cmd[1].torque_nm, g[1]);
}

}  // namespace
