// The daemon's factories (cpp/src/daemon/factories.hpp), from config text: which drive each
// protocol gets and with which parameters (checked on the frames it encodes), and what each
// controller type computes for a known state against the closed form of its law.
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <span>
#include <string>
#include <variant>

#include "daemon/factories.hpp"
#include "servoloop/core/error.hpp"
#include "servoloop/daemon/config.hpp"
#include "servoloop/daemon/runtime.hpp"
#include "servoloop/drivers/cia402_drive.hpp"
#include "servoloop/drivers/mit_codec.hpp"
#include "servoloop/drivers/mit_drive.hpp"
#include "servoloop/drivers/odrive_codec.hpp"
#include "servoloop/drivers/odrive_drive.hpp"
#include "servoloop/dynamics/algorithms.hpp"
#include "servoloop/dynamics/data.hpp"
#include "servoloop/dynamics/model.hpp"
#include "sim_rig.hpp"

namespace {

using namespace servoloop;
using namespace servoloop::daemon;
namespace fs = std::filesystem;

// One joint "j" on can0; `joint` adds keys to [joints.j], `tables` adds whole tables.
Config one_joint(const std::string& protocol, int node, const std::string& joint,
                 const std::string& tables = "[joints.j.controller]\ntype = \"pid\"\nkp = 1\n") {
  return parse_config("[buses.can0]\ninterface = \"vcan0\"\n[joints.j]\nbus = \"can0\"\nprotocol = \"" + protocol +
                      "\"\nnode_id = " + std::to_string(node) + "\ntorque_limit = 5.0\n" + joint + tables);
}
Config pid_joint(const std::string& controller_keys, const std::string& joint = "") {
  return one_joint("mit", 1, "model = \"AK80-6\"\n" + joint, "[joints.j.controller]\ntype = \"pid\"\n" + controller_keys);
}
Config controlled_joint(const std::string& controller_table) {
  return one_joint("mit", 1, "model = \"AK80-6\"\n", "[joints.j.controller]\n" + controller_table);
}

// The controller's torque for one joint at (q, v) towards setpoint (qr, vr, torque_ff).
double torque_of(control::Controller& c, double q, double v, servoloop::Setpoint sp) {
  const std::array<JointState, 1> states{JointState{q, v, 0.0, 0.0, 0, 0}};
  const std::array<servoloop::Setpoint, 1> setpoints{sp};
  std::array<JointCommand, 1> out{};
  c.update(states, setpoints, out);
  EXPECT_EQ(out[0].kp_nm_per_rad, 0.0) << "the daemon's controllers command torque";
  EXPECT_EQ(out[0].kd_nm_s_per_rad, 0.0);
  return out[0].torque_nm;
}

// --- make_drive -------------------------------------------------------------------------------

TEST(Factories, MitJointsGetAnMitDriveWithTheirModelsRanges) {
  const Config c = one_joint("mit", 7, "model = \"AK10-9\"\n");
  const auto drive = make_drive(c.joints[0]);
  EXPECT_EQ(drive->protocol(), "mit");
  EXPECT_EQ(drive->node_id(), 7u);
  const auto& mit = dynamic_cast<const drivers::MitDrive&>(*drive);
  EXPECT_EQ(mit.params().limits, *drivers::mit::model_limits("AK10-9"));
  // On the wire: a torque command to id 7, decodable with the AK10-9's ranges (+-65 N m).
  std::array<can::Frame, 2> f{};
  ASSERT_EQ(drive->encode_command(JointCommand{0, 0, 0, 0, 40.0}, f), 1u);
  EXPECT_EQ(f[0].id, 7u);
  const auto cmd = drivers::mit::decode_command(*drivers::mit::model_limits("AK10-9"), f[0].payload());
  ASSERT_TRUE(cmd.has_value());
  EXPECT_NEAR(cmd->torque_nm, 40.0, 130.0 / 4095);
}

TEST(Factories, AnUnknownMitModelIsAConfigErrorNamingTheKey) {
  // The parser refuses it against the protocol's catalogue; with a catalogue hook that lets it
  // through, the factory is the second line of defence.
  EXPECT_THROW(one_joint("mit", 1, "model = \"AK99-1\"\n"), ConfigError);
  ParseOptions anything;
  anything.known_models = [](const drivers::ProtocolInfo&) { return std::vector<std::string>{}; };
  const Config c = parse_config("[buses.can0]\ninterface = \"vcan0\"\n[joints.j]\nbus = \"can0\"\nprotocol = \"mit\"\n"
                                "node_id = 1\ntorque_limit = 5.0\nmodel = \"AK99-1\"\n[joints.j.controller]\n"
                                "type = \"pid\"\nkp = 1\n",
                                "<string>", anything);
  try {
    make_drive(c.joints[0]);
    ADD_FAILURE() << "no ConfigError";
  } catch (const ConfigError& e) {
    EXPECT_STREQ(e.what(), "joints.j.model: unknown MIT-mode model 'AK99-1'");
  }
  test::SimRig rig({});
  EXPECT_THROW(Runtime(c, rig.factory()), ConfigError) << "nor can the daemon start with it";
}

TEST(Factories, OdriveJointsGetATorqueModeAxisWithTheirGearRatio) {
  const Config c = one_joint("odrive", 3, "", "[joints.j.drive]\ngear_ratio = 9.0\n[joints.j.controller]\ntype = \"pid\"\nkp = 1\n");
  const auto drive = make_drive(c.joints[0]);
  EXPECT_EQ(drive->protocol(), "odrive");
  EXPECT_EQ(drive->node_id(), 3u);
  const auto& od = dynamic_cast<const drivers::OdriveDrive&>(*drive);
  EXPECT_EQ(od.params().gear_ratio, 9.0);
  EXPECT_EQ(od.params().mode, drivers::OdriveCommandMode::kTorque);
  // Enable selects torque control; a 9 N m joint torque is 1 N m at the motor.
  std::array<can::Frame, 3> f{};
  ASSERT_EQ(drive->encode_enable(f), 3u) << "Clear_Errors, Set_Controller_Mode, Set_Axis_State";
  const auto mode = drivers::odrive::decode(f[1]);
  ASSERT_TRUE(mode.has_value());
  const auto* scm = std::get_if<drivers::odrive::SetControllerMode>(&mode->message);
  ASSERT_NE(scm, nullptr);
  EXPECT_EQ(scm->control_mode, static_cast<std::uint32_t>(drivers::odrive::ControlMode::kTorque));
  ASSERT_EQ(drive->encode_command(JointCommand{0, 0, 0, 0, 9.0}, f), 1u);
  const auto torque = drivers::odrive::decode(f[0]);
  ASSERT_TRUE(torque.has_value());
  EXPECT_EQ(torque->node_id, 3u);
  const auto* sit = std::get_if<drivers::odrive::SetInputTorque>(&torque->message);
  ASSERT_NE(sit, nullptr);
  EXPECT_FLOAT_EQ(sit->input_torque_nm, 1.0F);
}

// Another firmware's flat_endpoints.json: its versions and ids come from the config, so set-up
// checks and writes those (docs/protocols/odrive.md).
TEST(Factories, OdriveEndpointIdsAndTheirFirmwareComeFromTheDriveTable) {
  const Config c = one_joint("odrive", 3, "",
                             "[joints.j.drive]\ntimeout_ms = 80\nfirmware = \"0.6.11\"\nhardware = \"4.4.58\"\n"
                             "watchdog_timeout_endpoint = 210\nenable_watchdog_endpoint = 211\n"
                             "[joints.j.controller]\ntype = \"pid\"\nkp = 1\n");
  const auto drive = make_drive(c.joints[0]);
  const auto& p = dynamic_cast<const drivers::OdriveDrive&>(*drive).params();
  EXPECT_EQ(p.watchdog_timeout_ms, 80u);
  EXPECT_EQ(p.endpoints.firmware, (drivers::odrive::FirmwareVersion{0, 6, 11}));
  EXPECT_EQ(p.endpoints.hardware, (drivers::odrive::HardwareVersion{4, 4, 58}));
  EXPECT_EQ(p.endpoints.watchdog_timeout_id, 210);
  EXPECT_EQ(p.endpoints.enable_watchdog_id, 211);
  for (const char* bad : {"0.6", "0.6.10.1", "0.6.256", "a.b.c", "0..1"}) {
    try {
      one_joint("odrive", 3, "", std::string("[joints.j.drive]\nfirmware = \"") + bad +
                                     "\"\n[joints.j.controller]\ntype = \"pid\"\nkp = 1\n");
      ADD_FAILURE() << bad << " accepted";
    } catch (const ConfigError& e) {
      EXPECT_NE(std::string(e.what()).find("joints.j.drive.firmware: expected a string: a version A.B.C"),
                std::string::npos)
          << e.what();
    }
  }
}

TEST(Factories, Cia402JointsGetACyclicSyncTorqueDriveWithTheirScalingAndHeartbeat) {
  const Config c = one_joint("cia402", 5, "",
                             "[joints.j.drive]\ngear_ratio = 3.0\nincrements_per_rev = 4096\nrated_torque = 0.5\n"
                             "heartbeat_ms = 40\n[joints.j.controller]\ntype = \"pid\"\nkp = 1\n");
  const auto drive = make_drive(c.joints[0]);
  EXPECT_EQ(drive->protocol(), "cia402");
  EXPECT_EQ(drive->node_id(), 5u);
  const auto& cia = dynamic_cast<const drivers::Cia402Drive&>(*drive);
  const drivers::Cia402DriveParams& p = cia.params();
  EXPECT_EQ(p.node_id, 5);
  EXPECT_EQ(p.mode, drivers::cia402::Mode::kCyclicSyncTorque);
  EXPECT_EQ(p.scaling.increments_per_rev, 4096.0);
  EXPECT_EQ(p.scaling.gear_ratio, 3.0);
  EXPECT_EQ(p.scaling.rated_torque_nm, 0.5);
  EXPECT_EQ(p.heartbeat_ms, 40);
  // One joint turn is 3 motor turns of 4096 increments; 0.3 N m at the joint is 0.1 N m at the
  // motor = 200 per mille of the 0.5 N m rated torque.
  EXPECT_EQ(p.scaling.position_to_drive(2.0 * std::numbers::pi), 3 * 4096);
  EXPECT_EQ(p.scaling.torque_to_drive(0.3), 200);
}

// --- make_controller --------------------------------------------------------------------------

TEST(Factories, PidControllerHasTheGainsTheLimitAndTheLoopsPeriod) {
  const Config c = pid_joint("kp = 20.0\nki = 10.0\nkd = 0.5\nderivative = \"measured\"\n");
  const auto pid = make_controller(c.joints[0], 500.0);
  ASSERT_EQ(pid->size(), 1u);
  // P and D on the first sample (the integral starts at zero).
  EXPECT_NEAR(torque_of(*pid, 0.0, 0.4, {0.1, 0, 0, 0}), 20.0 * 0.1 - 0.5 * 0.4, 0.1 * 10.0 * 0.002 + 1e-12);
  // The integral grows by ki e dt per sample at dt = 1/500 s: 100 samples of e = 0.1 add 0.2 N m.
  pid->reset();
  double u = 0.0;
  for (int k = 0; k < 100; ++k) u = torque_of(*pid, 0.0, 0.0, {0.1, 0, 0, 0});
  EXPECT_NEAR(u, 20.0 * 0.1 + 10.0 * 0.1 * 100 * 0.002, 10.0 * 0.1 * 0.002 + 1e-9);
  // The joint's torque_limit (5 N m) clamps it.
  pid->reset();
  EXPECT_EQ(torque_of(*pid, 0.0, 0.0, {1.0, 0, 0, 0}), 5.0);
  EXPECT_EQ(torque_of(*pid, 0.0, 0.0, {-1.0, 0, 0, 0}), -5.0);
}

TEST(Factories, PidOptionsReachTheController) {
  // continuous: the error 3 - (-3) = 6 rad wraps to 6 - 2 pi.
  const auto wrapped = make_controller(pid_joint("kp = 1.0\ncontinuous = true\n").joints[0], 1000.0);
  EXPECT_NEAR(torque_of(*wrapped, -3.0, 0.0, {3.0, 0, 0, 0}), 6.0 - 2.0 * std::numbers::pi, 1e-12);
  const auto plain = make_controller(pid_joint("kp = 0.5\n").joints[0], 1000.0);
  EXPECT_NEAR(torque_of(*plain, -3.0, 0.0, {3.0, 0, 0, 0}), 3.0, 1e-12);
  // deadband: errors below it count as zero.
  const auto dead = make_controller(pid_joint("kp = 10.0\ndeadband = 0.05\n").joints[0], 1000.0);
  EXPECT_EQ(torque_of(*dead, 0.0, 0.0, {0.04, 0, 0, 0}), 0.0);
  EXPECT_GT(torque_of(*dead, 0.0, 0.0, {0.2, 0, 0, 0}), 0.0);
  // torque_rate_limit: at 1 kHz and 100 N m/s, the command moves at most 0.1 N m per sample.
  const auto slow = make_controller(pid_joint("kp = 10.0\ntorque_rate_limit = 100.0\n").joints[0], 1000.0);
  EXPECT_NEAR(torque_of(*slow, 0.0, 0.0, {0.3, 0, 0, 0}), 0.1, 1e-12);
  EXPECT_NEAR(torque_of(*slow, 0.0, 0.0, {0.3, 0, 0, 0}), 0.2, 1e-12);
}

TEST(Factories, StateFeedbackControllerIsTauFfPlusKTimesTheStateError) {
  const auto c = make_controller(controlled_joint("type = \"state_feedback\"\ngain = [[20.0, 0.5]]\n").joints[0], 1000.0);
  ASSERT_EQ(c->size(), 1u);
  EXPECT_NEAR(torque_of(*c, 0.2, 0.4, {0.3, 1.0, 0, 0.25}), 0.25 + 20.0 * 0.1 + 0.5 * 0.6, 1e-12);
  EXPECT_EQ(torque_of(*c, 0.0, 0.0, {2.0, 0, 0, 0}), 5.0) << "clamped at torque_limit";
}

TEST(Factories, LqrControllerOfTheDoubleIntegratorHasTheClosedFormGain) {
  // A = [[0,1],[0,0]], B = [0;1], Q = I, R = 1: K = [1, sqrt(3)].
  const auto c = make_controller(
      controlled_joint("type = \"lqr\"\na = [[0, 1], [0, 0]]\nb = [[0], [1]]\nq = [1, 1]\nr = [1]\n").joints[0], 1000.0);
  EXPECT_NEAR(torque_of(*c, 0.0, 0.5, {0.4, 0, 0, 0}), 0.4 - std::sqrt(3.0) * 0.5, 1e-9);
}

TEST(Factories, PlaceControllerPutsTheClosedLoopPolesWhereAsked) {
  // x'' = -5 x' + 100 tau with poles -10 +- 10j: s^2 + (5 + 100 k2) s + 100 k1 = s^2 + 20 s + 200,
  // so K = [2, 0.15].
  const auto c = make_controller(
      controlled_joint("type = \"place\"\na = [[0, 1], [0, -5]]\nb = [[0], [100]]\npoles = [[-10, 10], [-10, -10]]\n")
          .joints[0],
      1000.0);
  EXPECT_NEAR(torque_of(*c, 0.0, 1.0, {0.5, 0, 0, 0}), 2.0 * 0.5 - 0.15 * 1.0, 1e-9);
}

// A pendulum: a rod of 1 kg whose centre of mass is 0.5 m from joint "j" (about z), izz 0.02 kg
// m^2 about the centre of mass: M = 0.02 + 1 * 0.5^2 = 0.27 kg m^2 and, with gravity along -y,
// g(q) = m g l cos(q) = 4.905 cos(q) N m.
fs::path pendulum_urdf() {
  const fs::path path = fs::temp_directory_path() / ("servoloop-pendulum-" + std::to_string(::getpid()) + ".urdf");
  std::ofstream(path) << R"(<?xml version="1.0"?>
<robot name="pendulum">
  <link name="base"/>
  <joint name="j" type="revolute">
    <parent link="base"/><child link="rod"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" velocity="10" effort="10"/>
  </joint>
  <link name="rod">
    <inertial><origin xyz="0.5 0 0"/><mass value="1.0"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.02"/></inertial>
  </link>
</robot>
)";
  return path;
}

TEST(Factories, ComputedTorqueOnOneJointIsMTimesThePdLawPlusGravity) {
  const fs::path urdf = pendulum_urdf();
  const auto c = make_controller(controlled_joint("type = \"computed_torque\"\nurdf = \"" + urdf.string() +
                                                  "\"\nkp = [100.0]\nkd = [20.0]\ngravity = [0.0, -9.81, 0.0]\n")
                                     .joints[0],
                                 1000.0);
  fs::remove(urdf);
  const double m = 0.27, q = 1.2;
  const double g = 1.0 * 9.81 * 0.5 * std::cos(q);
  EXPECT_NEAR(torque_of(*c, q, 0.0, {q, 0, 0, 0}), g, 1e-9) << "at the setpoint and at rest: gravity alone";
  // e = 0.01, e' = -0.05: tau = M (kp e + kd e') + g (no Coriolis term for one joint).
  EXPECT_NEAR(torque_of(*c, q, 0.05, {q + 0.01, 0, 0, 0}), m * (100.0 * 0.01 - 20.0 * 0.05) + g, 1e-9);
  EXPECT_NEAR(torque_of(*c, q, 0.0, {q + 0.02, 0, 0, 0}), m * 100.0 * 0.02 + g, 1e-9);
}

TEST(Factories, GravityPdOnOneJointIsThePdLawPlusGravity) {
  const fs::path urdf = pendulum_urdf();
  const auto c = make_controller(controlled_joint("type = \"gravity_pd\"\nurdf = \"" + urdf.string() +
                                                  "\"\nkp = [8.0]\nkd = [0.5]\ngravity = [0.0, -9.81, 0.0]\n")
                                     .joints[0],
                                 1000.0);
  fs::remove(urdf);
  const double q = 1.2, g = 1.0 * 9.81 * 0.5 * std::cos(q);
  EXPECT_NEAR(torque_of(*c, q, 0.2, {q + 0.1, 0, 0, 0}), 8.0 * 0.1 - 0.5 * 0.2 + g, 1e-9);
  EXPECT_EQ(torque_of(*c, q, 0.0, {q + 1.0, 0, 0, 0}), 5.0) << "clamped at torque_limit";
}

// --- make_group_controller --------------------------------------------------------------------

constexpr std::string_view kTwoJoints = R"(
[buses.can0]
interface = "vcan0"
[joints.shoulder]
bus = "can0"
protocol = "mit"
node_id = 1
model = "AK80-6"
torque_limit = 50.0
[joints.elbow]
bus = "can0"
protocol = "odrive"
node_id = 3
torque_limit = 2.0
)";

TEST(Factories, AnLqrGroupCouplesItsJointsInTheGroupsOrder) {
  // Two decoupled double integrators, Q = I, R = I: K = [[1, 0, sqrt3, 0], [0, 1, 0, sqrt3]] in
  // the group's order (elbow first).
  const Config c = parse_config(std::string(kTwoJoints) + R"(
[groups.arm]
joints = ["elbow", "shoulder"]
[groups.arm.controller]
type = "lqr"
a = [[0, 0, 1, 0], [0, 0, 0, 1], [0, 0, 0, 0], [0, 0, 0, 0]]
b = [[0, 0], [0, 0], [1, 0], [0, 1]]
q = [1, 1, 1, 1]
r = [1, 1]
)");
  const auto ctl = make_group_controller(c.groups[0], c);
  ASSERT_EQ(ctl->size(), 2u);
  const std::array<JointState, 2> states{JointState{0.0, 0.2, 0, 0, 0, 0}, JointState{0.0, 0.1, 0, 0, 0, 0}};
  std::array<servoloop::Setpoint, 2> setpoints{servoloop::Setpoint{0.5, 0, 0, 0}, servoloop::Setpoint{3.0, 0, 0, 0}};
  std::array<JointCommand, 2> out{};
  ctl->update(states, setpoints, out);
  EXPECT_NEAR(out[0].torque_nm, 0.5 - std::sqrt(3.0) * 0.2, 1e-9) << "elbow";
  EXPECT_NEAR(out[1].torque_nm, 3.0 - std::sqrt(3.0) * 0.1, 1e-9) << "shoulder: above elbow's 2 N m limit, below its own 50";
  // Each torque is clamped to its own joint's limit, in the group's order.
  setpoints[0].position_rad = 5.0;
  ctl->update(states, setpoints, out);
  EXPECT_EQ(out[0].torque_nm, 2.0) << "elbow's torque_limit";
}

TEST(Factories, AGravityPdGroupAddsTheUrdfsGravityToEachJoint) {
  const std::string urdf = std::string(SERVOLOOP_TEST_DATA) + "/urdf/planar2.urdf";
  const Config c = parse_config(std::string(kTwoJoints) + R"(
[groups.arm]
joints = ["shoulder", "elbow"]
[groups.arm.controller]
type = "gravity_pd"
urdf = ")" + urdf + R"("
kp = [10, 4]
kd = [1, 0.5]
gravity = [0, -9.81, 0]
)");
  const auto ctl = make_group_controller(c.groups[0], c);
  ASSERT_EQ(ctl->size(), 2u);
  const std::array<JointState, 2> states{JointState{0.3, 0.1, 0, 0, 0, 0}, JointState{-0.7, -0.2, 0, 0, 0, 0}};
  const std::array<servoloop::Setpoint, 2> setpoints{servoloop::Setpoint{0.35, 0, 0, 0},
                                                     servoloop::Setpoint{-0.6, 0, 0, 0}};
  std::array<JointCommand, 2> out{};
  ctl->update(states, setpoints, out);
  auto model = dynamics::Model::from_urdf_file(urdf);
  model.set_gravity({0.0, -9.81, 0.0});
  dynamics::Data data(model);
  const Eigen::VectorXd g = dynamics::gravity(model, data, Eigen::Vector2d(0.3, -0.7));
  EXPECT_NEAR(out[0].torque_nm, 10.0 * 0.05 - 1.0 * 0.1 + g(0), 1e-9);
  EXPECT_NEAR(out[1].torque_nm, std::clamp(4.0 * 0.1 + 0.5 * 0.2 + g(1), -2.0, 2.0), 1e-9);
}

// --- setpoint_limits ------------------------------------------------------------------------

TEST(Factories, SetpointLimitsComeFromTheTrajectoryTableOnly) {
  EXPECT_FALSE(setpoint_limits(pid_joint("kp = 1\n").joints[0]).has_value());
  const Config c = one_joint("mit", 1, "model = \"AK80-6\"\n",
                             "[joints.j.controller]\ntype = \"pid\"\nkp = 1\n[joints.j.trajectory]\nmax_velocity = 2.5\n"
                             "max_acceleration = 12.0\nmax_jerk = 150.0\n");
  const auto lim = setpoint_limits(c.joints[0]);
  ASSERT_TRUE(lim.has_value());
  EXPECT_EQ(lim->max_velocity, 2.5);
  EXPECT_EQ(lim->max_acceleration, 12.0);
  EXPECT_EQ(lim->max_jerk, 150.0);
}

}  // namespace
