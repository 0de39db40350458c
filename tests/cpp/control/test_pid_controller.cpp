// PidController: the Controller the loop runs per joint group. Checks the signal routing
// (setpoint position/torque, measured position/velocity -> pure torque command), per-joint
// options, and that bad spans or options are a fault or a ConfigError, never a crash.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include "servoloop/control/pid_controller.hpp"
#include "servoloop/core/error.hpp"

namespace {

using servoloop::ConfigError;
using servoloop::control::AntiWindup;
using servoloop::control::DerivativeMode;
using servoloop::control::PidController;
using servoloop::control::PidControllerOptions;
using servoloop::control::PidJointOptions;
using servoloop::Setpoint;
using servoloop::JointCommand;
using servoloop::JointState;

PidControllerOptions two_joints() {
  PidControllerOptions o;
  o.dt_s = 0.001;
  PidJointOptions measured;
  measured.kp = 10.0;
  measured.kd = 0.5;
  measured.derivative = DerivativeMode::kMeasured;
  measured.torque_limit_nm = 4.0;
  PidJointOptions filtered = measured;
  filtered.derivative = DerivativeMode::kFiltered;
  filtered.tf = 0.01;
  o.joints = {measured, filtered};
  return o;
}

TEST(PidController, RoutesPositionVelocityAndFeedforwardToATorqueCommand) {
  PidController c(two_joints());
  ASSERT_EQ(c.size(), 2u);
  std::vector<JointState> states(2);
  std::vector<Setpoint> setpoints(2);
  std::vector<JointCommand> commands(2);
  for (auto& cmd : commands) cmd.kp_nm_per_rad = cmd.kd_nm_s_per_rad = 99.0;  // must be cleared
  states[0].position_rad = 0.1;
  states[0].velocity_rad_s = 2.0;
  states[1].position_rad = 0.1;
  states[1].velocity_rad_s = 2.0;  // ignored by the filtered joint
  setpoints[0].position_rad = 0.2;
  setpoints[0].torque_ff_nm = 0.25;
  setpoints[1].position_rad = 0.2;
  c.update(states, setpoints, commands);
  EXPECT_NEAR(commands[0].torque_nm, 10.0 * 0.1 - 0.5 * 2.0 + 0.25, 1e-12);
  EXPECT_NEAR(commands[1].torque_nm, 10.0 * 0.1, 1e-12);  // first sample: no derivative
  for (const auto& cmd : commands) {
    EXPECT_EQ(cmd.kp_nm_per_rad, 0.0);
    EXPECT_EQ(cmd.kd_nm_s_per_rad, 0.0);
    EXPECT_EQ(cmd.position_rad, 0.0);
  }
  EXPECT_FALSE(c.fault());
}

TEST(PidController, TorqueLimitIsTheOutputLimit) {
  PidController c(two_joints());
  std::vector<JointState> states(2);
  std::vector<Setpoint> setpoints(2);
  std::vector<JointCommand> commands(2);
  setpoints[0].position_rad = 10.0;
  setpoints[1].position_rad = -10.0;
  c.update(states, setpoints, commands);
  EXPECT_EQ(commands[0].torque_nm, 4.0);
  EXPECT_EQ(commands[1].torque_nm, -4.0);
}

TEST(PidController, IntegralLimitAndAntiWindupPerJoint) {
  PidControllerOptions o;
  o.dt_s = 0.01;
  PidJointOptions j;
  j.ki = 10.0;
  j.integral_limit = 0.5;
  j.anti_windup = AntiWindup::kNone;
  o.joints = {j};
  PidController c(o);
  std::vector<JointState> states(1);
  std::vector<Setpoint> setpoints(1);
  std::vector<JointCommand> commands(1);
  setpoints[0].position_rad = 1.0;
  for (int k = 0; k < 100; ++k) c.update(states, setpoints, commands);
  EXPECT_DOUBLE_EQ(commands[0].torque_nm, 0.5);
  EXPECT_DOUBLE_EQ(c.pid().integral()[0], 0.5);
}

TEST(PidController, WrongSpanSizesHoldTheCommandAndLatchAFault) {
  PidController c(two_joints());
  std::vector<JointState> states(2);
  std::vector<Setpoint> setpoints(2);
  std::vector<JointCommand> commands(2);
  setpoints[0].position_rad = 0.1;
  c.update(states, setpoints, commands);
  const double held = commands[0].torque_nm;
  std::vector<JointState> short_states(1);
  setpoints[0].position_rad = 0.3;
  c.update(short_states, setpoints, commands);
  EXPECT_TRUE(c.fault());
  EXPECT_EQ(commands[0].torque_nm, held);
  std::vector<JointCommand> one(1);
  c.update(states, setpoints, one);  // too few commands: written as far as they go
  EXPECT_EQ(one[0].torque_nm, held);
  c.reset();
  EXPECT_FALSE(c.fault());
}

TEST(PidController, NanFeedbackIsAFault) {
  PidController c(two_joints());
  std::vector<JointState> states(2);
  std::vector<Setpoint> setpoints(2);
  std::vector<JointCommand> commands(2);
  c.update(states, setpoints, commands);
  states[1].position_rad = std::numeric_limits<double>::quiet_NaN();
  c.update(states, setpoints, commands);
  EXPECT_TRUE(c.fault());
  EXPECT_TRUE(std::isfinite(commands[0].torque_nm));
}

TEST(PidController, BadOptionsNameTheJoint) {
  PidControllerOptions o = two_joints();
  o.joints[1].torque_limit_nm = 0.0;
  try {
    PidController c(o);
    FAIL() << "expected ConfigError";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("joints[1].torque_limit_nm"), std::string::npos)
        << e.what();
  }
  o = two_joints();
  o.joints[0].kd = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(PidController{o}, ConfigError);
  o = two_joints();
  o.joints.clear();
  EXPECT_THROW(PidController{o}, ConfigError);
}

}  // namespace
