// The recursive algorithms against the textbook closed form of a 2-link planar arm (Spong,
// Hutchinson, Vidyasagar, "Robot Modeling and Control", sec. 7.4), and their mutual consistency.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "arms.hpp"
#include "servoloop/dynamics/algorithms.hpp"

namespace {

using namespace servoloop::dynamics;
using servoloop::dynamics::test::PlanarArm;

struct ClosedForm {
  Eigen::Matrix2d m, c;
  Eigen::Vector2d g;
};

ClosedForm closed_form(const PlanarArm& a, const Eigen::Vector2d& q, const Eigen::Vector2d& qd) {
  ClosedForm out;
  const double c2 = std::cos(q[1]), s2 = std::sin(q[1]);
  out.m(0, 0) = a.m1 * a.lc1 * a.lc1 + a.m2 * (a.l1 * a.l1 + a.lc2 * a.lc2 + 2 * a.l1 * a.lc2 * c2) + a.i1 + a.i2;
  out.m(0, 1) = out.m(1, 0) = a.m2 * (a.lc2 * a.lc2 + a.l1 * a.lc2 * c2) + a.i2;
  out.m(1, 1) = a.m2 * a.lc2 * a.lc2 + a.i2;
  const double h = -a.m2 * a.l1 * a.lc2 * s2;
  out.c << h * qd[1], h * (qd[0] + qd[1]), -h * qd[0], 0.0;
  const double c1 = std::cos(q[0]), c12 = std::cos(q[0] + q[1]);
  out.g << (a.m1 * a.lc1 + a.m2 * a.l1) * a.g * c1 + a.m2 * a.lc2 * a.g * c12, a.m2 * a.lc2 * a.g * c12;
  return out;
}

class PlanarArmTest : public ::testing::Test {
 protected:
  PlanarArm arm;
  Model model = arm.model();
  Data data{model};
  std::mt19937 rng{7};
  Eigen::Vector2d random(double scale) {
    std::uniform_real_distribution<double> u(-scale, scale);
    return {u(rng), u(rng)};
  }
};

TEST_F(PlanarArmTest, MassCoriolisGravityMatchTheClosedForm) {
  for (int trial = 0; trial < 20; ++trial) {
    const Eigen::Vector2d q = random(M_PI), qd = random(3.0);
    const ClosedForm cf = closed_form(arm, q, qd);
    EXPECT_TRUE(crba(model, data, q).isApprox(cf.m, 1e-13)) << crba(model, data, q);
    EXPECT_LT((coriolis_matrix(model, data, q, qd) - cf.c).cwiseAbs().maxCoeff(), 1e-12);
    EXPECT_LT((gravity(model, data, q) - cf.g).cwiseAbs().maxCoeff(), 1e-12);
    EXPECT_LT((nonlinear_effects(model, data, q, qd) - (cf.c * qd + cf.g)).cwiseAbs().maxCoeff(), 1e-12);
  }
}

TEST_F(PlanarArmTest, RneaIsMqddPlusNonlinearAndAbaInvertsIt) {
  for (int trial = 0; trial < 20; ++trial) {
    const Eigen::Vector2d q = random(M_PI), qd = random(3.0), qdd = random(10.0);
    const ClosedForm cf = closed_form(arm, q, qd);
    const Eigen::Vector2d tau = rnea(model, data, q, qd, qdd);
    EXPECT_LT((tau - (cf.m * qdd + cf.c * qd + cf.g)).cwiseAbs().maxCoeff(), 1e-12);
    EXPECT_LT((aba(model, data, q, qd, tau) - qdd).cwiseAbs().maxCoeff(), 1e-11);
  }
}

TEST_F(PlanarArmTest, MdotMinusTwoCIsSkew) {
  const Eigen::Vector2d q = random(M_PI), qd = random(3.0);
  const double h = 1e-6;
  const Eigen::MatrixXd m_plus = crba(model, data, q + h * qd);
  const Eigen::MatrixXd m_minus = crba(model, data, q - h * qd);
  const Eigen::MatrixXd m_dot = (m_plus - m_minus) / (2 * h);
  const Eigen::MatrixXd n = m_dot - 2 * coriolis_matrix(model, data, q, qd);
  EXPECT_LT((n + n.transpose()).cwiseAbs().maxCoeff(), 1e-8);
  EXPECT_GT(n.cwiseAbs().maxCoeff(), 1e-3);  // not trivially zero
}

TEST_F(PlanarArmTest, KinematicsAndJacobianOfTheTip) {
  Model m = model;
  m.add_link({"tip", "link2",
              {"tip_mount", JointType::kFixed, Transform::from_xyz_rpy({arm.l2, 0, 0}, {0, 0, 0}), {}, {}},
              {}});
  Data d(m);
  const Eigen::Vector2d q = random(M_PI);
  forward_kinematics(m, d, q);
  const std::size_t tip = m.link_index("tip");
  const double x = arm.l1 * std::cos(q[0]) + arm.l2 * std::cos(q[0] + q[1]);
  const double y = arm.l1 * std::sin(q[0]) + arm.l2 * std::sin(q[0] + q[1]);
  EXPECT_LT((d.link_placements[tip].translation - Vector3(x, y, 0)).norm(), 1e-14);
  Matrix6X j(6, 2);
  ASSERT_TRUE(frame_jacobian(m, d, q, tip, j));
  Matrix6X expected = Matrix6X::Zero(6, 2);
  expected.col(0) << -y, x, 0, 0, 0, 1;
  expected.col(1) << -arm.l2 * std::sin(q[0] + q[1]), arm.l2 * std::cos(q[0] + q[1]), 0, 0, 0, 1;
  EXPECT_LT((j - expected).cwiseAbs().maxCoeff(), 1e-14);
  Matrix6X wrong(6, 3);
  EXPECT_FALSE(frame_jacobian(m, d, q, tip, wrong));
  EXPECT_FALSE(frame_jacobian(m, d, q, 99, j));
}

TEST_F(PlanarArmTest, WrongSizesGiveNaNNotAReadOutOfBounds) {
  const Eigen::Vector3d q3 = Eigen::Vector3d::Zero();
  const Eigen::Vector2d q2 = Eigen::Vector2d::Zero();
  EXPECT_TRUE(rnea(model, data, q3, q2, q2).hasNaN());
  EXPECT_TRUE(aba(model, data, q2, q3, q2).hasNaN());
  EXPECT_TRUE(crba(model, data, q3).hasNaN());
  EXPECT_TRUE(coriolis_matrix(model, data, q2, q3).hasNaN());
  EXPECT_FALSE(rnea(model, data, q2, q2, q2).hasNaN());
}

TEST(DynamicsModel, FixedLinkMassMergesIntoItsBody) {
  // A point mass welded to link1 adds m |r|^2 to M11 only (r: its distance from the shoulder axis).
  PlanarArm arm;
  Model welded = arm.model();
  welded.add_link({"weight", "link1",
                   {"weld", JointType::kFixed, Transform::from_xyz_rpy({0.3, 0.1, 0}, {0, 0, 0.4}), {}, {}},
                   {0.7, Vector3(0.0, 0.1, 0.0), Matrix3::Zero()}});
  Data d(welded);
  const Eigen::Vector2d q(0.4, -0.9);
  const Eigen::MatrixXd m_welded = crba(welded, d, q);
  Model plain = arm.model();
  Data dp(plain);
  const Eigen::MatrixXd m_plain = crba(plain, dp, q);
  // Point mass position in link1: weld origin + Rz(0.4) * (0, 0.1, 0).
  const Vector3 p1 = Transform::from_xyz_rpy({0.3, 0.1, 0}, {0, 0, 0.4}).act({0.0, 0.1, 0.0});
  // Its velocity depends only on qd1: v = qd1 * z x R(q1) p1, so M11 += 0.7 |p1_xy|^2.
  Eigen::Matrix2d expected = m_plain;
  expected(0, 0) += 0.7 * p1.head<2>().squaredNorm();
  EXPECT_TRUE(m_welded.isApprox(expected, 1e-14));
  EXPECT_FALSE(m_welded.isApprox(m_plain, 1e-6));
}

// A chain whose joint axes are coordinate axes of either sign, revolute and prismatic: Model
// marks them (Body::axis_index) and the algorithms take their fast path.
Model coordinate_axis_chain(double tilt) {
  // tilt moves each axis off its coordinate axis by that much (0: exactly on it).
  const Vector3 axes[4] = {{tilt, 0, 1}, {0, -1, tilt}, {1, tilt, 0}, {tilt, 0, -1}};
  const JointType types[4] = {JointType::kRevolute, JointType::kContinuous, JointType::kRevolute,
                              JointType::kPrismatic};
  const char* links[4] = {"l0", "l1", "l2", "l3"};
  const char* joints[4] = {"j0", "j1", "j2", "j3"};
  Model m("base");
  std::string parent = "base";
  for (int i = 0; i < 4; ++i) {
    Matrix3 inertia;
    inertia << 0.05 + 0.01 * i, 0.002, -0.001, 0.002, 0.04, 0.003, -0.001, 0.003, 0.03;
    const std::string name = links[i];
    m.add_link({name, parent,
                {joints[i], types[i],
                 Transform::from_xyz_rpy({0.1, 0.05 * i, 0.2}, {0.3 * i, -0.2, 0.1 + 0.4 * i}), axes[i], {}},
                {1.0 + i, Vector3(0.05, -0.02 * i, 0.1), inertia}});
    parent = name;
  }
  return m;
}

TEST(DynamicsModel, CoordinateAxesTakeTheFastPathAndAgreeWithTheGeneralFormula) {
  const Model exact = coordinate_axis_chain(0.0);
  // 1e-300 keeps the axis (to rounding) but not exactly on a coordinate axis: the general path.
  const Model general = coordinate_axis_chain(1e-300);
  for (int i = 0; i < 4; ++i) {
    const int want = i == 1 ? 1 : (i == 2 ? 0 : 2);
    EXPECT_EQ(exact.bodies()[static_cast<std::size_t>(i)].axis_index, want) << i;
    EXPECT_EQ(general.bodies()[static_cast<std::size_t>(i)].axis_index, -1) << i;
  }
  Data de(exact), dg(general);
  const Eigen::Vector4d q(0.7, -1.3, 2.1, 0.15), qd(0.4, -0.9, 1.5, -0.3), qdd(-2.0, 0.5, 1.1, 0.8);
  const Eigen::Vector4d tau(1.5, -0.4, 0.9, 2.0);
  const auto same = [](const auto& a, const auto& b) { return (a - b).cwiseAbs().maxCoeff() < 1e-12; };
  EXPECT_TRUE(same(crba(exact, de, q), crba(general, dg, q)));
  EXPECT_TRUE(same(rnea(exact, de, q, qd, qdd), rnea(general, dg, q, qd, qdd)));
  EXPECT_TRUE(same(aba(exact, de, q, qd, tau), aba(general, dg, q, qd, tau)));
  EXPECT_TRUE(same(coriolis_matrix(exact, de, q, qd), coriolis_matrix(general, dg, q, qd)));
  forward_kinematics(exact, de, q);
  forward_kinematics(general, dg, q);
  EXPECT_TRUE(same(de.link_placements.back().matrix(), dg.link_placements.back().matrix()));
  // CRBA is the inertia of RNEA: M qdd = rnea(q, 0, qdd) - rnea(q, 0, 0) on the fast path too.
  const Eigen::Vector4d zero = Eigen::Vector4d::Zero();
  const Eigen::Vector4d bias = rnea(exact, de, q, zero, zero);
  const Eigen::Vector4d mqdd = rnea(exact, de, q, zero, qdd) - bias;
  EXPECT_TRUE(same(crba(exact, de, q) * qdd, mqdd));
}

}  // namespace
