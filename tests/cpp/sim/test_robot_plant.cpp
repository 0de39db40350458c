// RobotPlant: the planar2 arm falling under gravity, checked against the closed-form two-link
// dynamics written out here (not our ABA): first sub-step acceleration and energy conservation;
// allocation-free step; two simulated MIT drives sharing the arm, held by drive-side PD plus a
// closed-form gravity feedforward from the real host-side MitDrive over a VirtualBus.
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <string>

#include <Eigen/Dense>

#include "alloc_counter.hpp"
#include "servoloop/can/virtual_bus.hpp"
#include "servoloop/core/error.hpp"
#include "servoloop/drivers/mit_drive.hpp"
#include "servoloop/dynamics/model.hpp"
#include "servoloop/sim/robot_plant.hpp"
#include "servoloop/sim/sim_runner.hpp"

namespace mit = servoloop::drivers::mit;
using servoloop::dynamics::Model;
using servoloop::sim::RobotPlant;

namespace {

constexpr double kG = 9.81;
// planar2.urdf: uniform rods, lengths l, masses m, centre r = l/2, inertia m l^2/12 about it.
constexpr double kL1 = 1.0, kM1 = 2.0, kR1 = 0.5, kI1 = 2.0 / 12.0;
constexpr double kM2 = 1.5, kR2 = 0.4, kI2 = 0.08;

Model arm() {
  Model m = Model::from_urdf_file(std::string(SERVOLOOP_TEST_DATA) + "/urdf/planar2.urdf");
  m.set_gravity({0.0, -kG, 0.0});
  return m;
}

Eigen::Matrix2d mass(const Eigen::Vector2d& q) {
  const double c2 = std::cos(q[1]);
  Eigen::Matrix2d m;
  m(0, 0) = kI1 + kM1 * kR1 * kR1 + kI2 + kM2 * (kL1 * kL1 + kR2 * kR2 + 2 * kL1 * kR2 * c2);
  m(0, 1) = m(1, 0) = kI2 + kM2 * (kR2 * kR2 + kL1 * kR2 * c2);
  m(1, 1) = kI2 + kM2 * kR2 * kR2;
  return m;
}

/// dV/dq: the torque that holds the arm still (gravity along -y).
Eigen::Vector2d gravity_torque(const Eigen::Vector2d& q) {
  const double c1 = std::cos(q[0]), c12 = std::cos(q[0] + q[1]);
  return {kG * (kM1 * kR1 * c1 + kM2 * (kL1 * c1 + kR2 * c12)), kG * kM2 * kR2 * c12};
}

double energy(const Eigen::Vector2d& q, const Eigen::Vector2d& qd) {
  const double y1 = kR1 * std::sin(q[0]);
  const double y2 = kL1 * std::sin(q[0]) + kR2 * std::sin(q[0] + q[1]);
  return 0.5 * qd.dot(mass(q) * qd) + kG * (kM1 * y1 + kM2 * y2);
}

const Eigen::Vector2d kStart{0.3, -0.5};

}  // namespace

TEST(RobotPlant, FirstStepFollowsTheClosedFormAcceleration) {
  RobotPlant robot(arm(), {}, kStart);
  ASSERT_EQ(robot.size(), 2u);
  constexpr double dt = 1e-4;
  robot.step(dt);
  // At rest: M qdd = -g(q); semi-implicit Euler gives qd = dt qdd, q = q0 + dt^2 qdd.
  const Eigen::Vector2d qdd = mass(kStart).ldlt().solve(-gravity_torque(kStart));
  for (int i = 0; i < 2; ++i) {
    EXPECT_NEAR(robot.qd()[i], dt * qdd[i], 1e-9 * std::abs(dt * qdd[i]) + 1e-15) << i;
    EXPECT_NEAR(robot.q()[i], kStart[i] + dt * dt * qdd[i], 1e-12) << i;
  }
  EXPECT_LT(robot.qd()[0], 0.0);  // the shoulder falls
}

TEST(RobotPlant, ConservesEnergyWithoutFriction) {
  RobotPlant robot(arm(), {}, kStart);
  const double e0 = energy(kStart, Eigen::Vector2d::Zero());
  double worst = 0.0;
  for (int k = 0; k < 100'000; ++k) {  // 1 s at 10 us
    robot.step(1e-5);
    if (k % 1000 == 0) worst = std::max(worst, std::abs(energy(robot.q(), robot.qd()) - e0));
  }
  EXPECT_GT(robot.qd().norm(), 1.0);  // it really swung
  EXPECT_LT(worst, 1e-3 * std::abs(e0) + 1e-3);
}

TEST(RobotPlant, ViscousFrictionDissipates) {
  RobotPlant robot(arm(), Eigen::VectorXd::Constant(1, 2.0), kStart);
  const double e0 = energy(kStart, Eigen::Vector2d::Zero());
  for (int k = 0; k < 20'000; ++k) robot.step(1e-4);
  EXPECT_LT(energy(robot.q(), robot.qd()), e0 - 1.0);
}

TEST(RobotPlant, StepIsAllocationFree) {
  RobotPlant robot(arm(), {}, kStart);
  robot.set_torque(0, 1.0);
  servoloop::test::AllocationGuard g;
  for (int k = 0; k < 100; ++k) robot.step(1e-4);
  robot.set_torque(1, std::nan(""));
  EXPECT_EQ(g.count(), 0u);
  EXPECT_EQ(robot.tau()[1], 0.0);
}

TEST(RobotPlant, RejectsBadSizesAndValues) {
  EXPECT_THROW(RobotPlant(arm(), Eigen::Vector3d(0, 0, 0)), servoloop::ConfigError);
  EXPECT_THROW(RobotPlant(arm(), Eigen::VectorXd::Constant(1, -1.0)), servoloop::ConfigError);
  EXPECT_THROW(RobotPlant(arm(), {}, Eigen::VectorXd::Constant(3, 0.0)), servoloop::ConfigError);
  RobotPlant robot(arm());
  servoloop::sim::SimulatedMitDriveParams p;
  p.limits = *mit::model_limits("AK80-6");
  EXPECT_THROW(servoloop::sim::SimulatedMitDrive(p, robot, 2), servoloop::ConfigError);
}

TEST(RobotPlant, MitDrivesHoldTheArmAgainstGravity) {
  servoloop::can::VirtualBusHub hub;
  servoloop::can::VirtualBus host_bus{hub}, sim_bus{hub};
  servoloop::sim::SimRunner runner{sim_bus};
  const Eigen::Vector2d start{1.3, 0.2};  // near upright: gravity torques well within AK80-6's 18 N m
  auto& robot = runner.add_plant(std::make_unique<RobotPlant>(arm(), Eigen::VectorXd::Constant(1, 3.0), start));
  const auto host_params = [](std::uint32_t node) {
    servoloop::drivers::MitDriveParams hp;
    hp.node_id = node;
    hp.limits = *mit::model_limits("AK80-6");
    return hp;
  };
  std::array<servoloop::drivers::MitDrive, 2> host{servoloop::drivers::MitDrive(host_params(1)),
                                                   servoloop::drivers::MitDrive(host_params(2))};
  for (std::uint32_t j = 0; j < 2; ++j) {
    servoloop::sim::SimulatedMitDriveParams sp;
    sp.node_id = j + 1;
    sp.limits = *mit::model_limits("AK80-6");
    runner.add(std::make_unique<servoloop::sim::SimulatedMitDrive>(sp, robot, j));
  }
  std::array<servoloop::can::Frame, 4> tx{};
  std::array<servoloop::can::Frame, 16> rx{};
  const auto cycle = [&](auto encode) {
    for (std::size_t j = 0; j < 2; ++j) {
      const std::size_t n = encode(j);
      for (std::size_t i = 0; i < n; ++i) ASSERT_EQ(host_bus.send(tx[i]), servoloop::can::SendStatus::kOk);
    }
    runner.step(1'000'000);
    const std::size_t n = host_bus.receive(rx);
    for (std::size_t i = 0; i < n; ++i) {
      for (auto& h : host) h.handle(rx[i]);
    }
  };
  cycle([&](std::size_t j) { return host[j].encode_enable(tx); });
  const Eigen::Vector2d target{1.4, 0.1};
  const Eigen::Vector2d ff = gravity_torque(target);
  for (int k = 0; k < 10'000; ++k) {  // 10 s: the shoulder loop (I ~ 3.7 kg m^2) is slow
    cycle([&](std::size_t j) {
      return host[j].encode_command({target[static_cast<Eigen::Index>(j)], 0.0, 60.0, 5.0,
                                     ff[static_cast<Eigen::Index>(j)]}, tx);
    });
  }
  for (std::size_t j = 0; j < 2; ++j) {
    // 16-bit position and 12-bit torque quantization of AK80-6: a few mrad.
    EXPECT_NEAR(host[j].state().position_rad, target[static_cast<Eigen::Index>(j)], 5e-3) << j;
    EXPECT_NEAR(robot.q()[static_cast<Eigen::Index>(j)], target[static_cast<Eigen::Index>(j)], 5e-3) << j;
    EXPECT_NEAR(host[j].state().velocity_rad_s, 0.0, 0.05) << j;
    EXPECT_NEAR(host[j].state().torque_nm, ff[static_cast<Eigen::Index>(j)], 60.0 * 5e-3) << j;  // kp x position band
  }
  // Without the drives' torque the arm falls: the plant really is coupled to them.
  cycle([&](std::size_t j) { return host[j].encode_disable(tx); });
  for (int k = 0; k < 1000; ++k) runner.step(1'000'000);
  EXPECT_LT(robot.q()[0], target[0] - 0.1);
  // Stepping a running arm through the runner allocates nothing either.
  servoloop::test::AllocationGuard g;
  runner.step(1'000'000);
  EXPECT_EQ(g.count(), 0u);
}
