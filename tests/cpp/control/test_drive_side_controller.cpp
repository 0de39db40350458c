// DriveSideController: what a drive following a target is sent each cycle (drive_position /
// drive_velocity), without a model: the gains of its mode, the setpoint as target, the setpoint's
// torque_ff within the limit, and, with no setpoints to follow, where the joint is.
#include <gtest/gtest.h>

#include <array>
#include <vector>

#include "servoloop/control/drive_side_controller.hpp"
#include "servoloop/core/error.hpp"

namespace {

using namespace servoloop;
using control::DriveSideController;
using control::DriveSideJoint;
using control::Feedforward;

TEST(DriveSideController, PositionModeSendsTheSetpointWithItsGainsAndTheClampedTorqueFeedforward) {
  DriveSideController c(CommandMode::kPosition, {{20.0, 0.6, 3.0}, {5.0, 0.1, 1.0}}, Feedforward::kNone, nullptr);
  std::array<JointState, 2> states{};
  std::array<Setpoint, 2> sp{};
  sp[0].position_rad = 0.7;
  sp[0].velocity_rad_s = 1.5;
  sp[0].torque_ff_nm = 0.4;
  sp[1].position_rad = -0.2;
  sp[1].torque_ff_nm = 9.0;  // beyond the 1 N m limit
  std::array<JointCommand, 2> cmd{};
  c.update(states, sp, cmd);
  EXPECT_EQ(cmd[0].position_rad, 0.7);
  EXPECT_EQ(cmd[0].velocity_rad_s, 1.5);
  EXPECT_EQ(cmd[0].kp_nm_per_rad, 20.0);
  EXPECT_EQ(cmd[0].kd_nm_s_per_rad, 0.6);
  EXPECT_EQ(cmd[0].torque_nm, 0.4);
  EXPECT_EQ(cmd[1].torque_nm, 1.0);
}

TEST(DriveSideController, VelocityModeSendsNoStiffness) {
  DriveSideController c(CommandMode::kVelocity, {{20.0, 0.4, 3.0}}, Feedforward::kNone, nullptr);
  std::array<JointState, 1> states{};
  std::array<Setpoint, 1> sp{};
  sp[0].velocity_rad_s = 2.0;
  std::array<JointCommand, 1> cmd{};
  c.update(states, sp, cmd);
  EXPECT_EQ(cmd[0].kp_nm_per_rad, 0.0);
  EXPECT_EQ(cmd[0].kd_nm_s_per_rad, 0.4);
  EXPECT_EQ(cmd[0].velocity_rad_s, 2.0);
}

// A position-mode drive sent position 0 would seek it: with no setpoints it is sent where it is.
TEST(DriveSideController, WithoutSetpointsEachJointIsAskedToStayWhereItIs) {
  DriveSideController c(CommandMode::kPosition, {{20.0, 0.6, 3.0}, {20.0, 0.6, 3.0}}, Feedforward::kNone, nullptr);
  std::array<JointState, 2> states{};
  states[0].position_rad = 1.25;
  states[1].position_rad = -0.5;
  std::array<JointCommand, 2> cmd{};
  cmd[0].torque_nm = 2.0;
  c.update(states, std::span<const Setpoint>{}, cmd);
  EXPECT_EQ(cmd[0].position_rad, 1.25);
  EXPECT_EQ(cmd[1].position_rad, -0.5);
  EXPECT_EQ(cmd[0].torque_nm, 0.0);
}

TEST(DriveSideController, TorqueModeAModelFeedforwardWithoutAModelAndBadGainsAreRefused) {
  EXPECT_THROW(DriveSideController(CommandMode::kTorque, {{1.0, 0.1, 1.0}}, Feedforward::kNone, nullptr), ConfigError);
  EXPECT_THROW(DriveSideController(CommandMode::kPosition, {{1.0, 0.1, 1.0}}, Feedforward::kGravity, nullptr),
               ConfigError);
  EXPECT_THROW(DriveSideController(CommandMode::kPosition, {{-1.0, 0.1, 1.0}}, Feedforward::kNone, nullptr), ConfigError);
  EXPECT_THROW(DriveSideController(CommandMode::kPosition, {{1.0, 0.1, 0.0}}, Feedforward::kNone, nullptr), ConfigError);
}

}  // namespace
