// Drive-side control (controller types drive_position and drive_velocity) in lockstep on the
// assembled daemon (config text -> Runtime -> simulated drives): each protocol is put in its
// own mode (MIT impedance with the configured kp/kd, ODrive POSITION/VELOCITY_CONTROL with its
// gains set at enable, CiA 402 CSP/CSV in 6061h with the feedforward PDO), the joints follow the
// setpoint with the drive's own loop, the fault reactions mean what they say in these modes,
// and what a drive cannot carry is refused at load with the key.
#include <gtest/gtest.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <utility>
#include <cmath>
#include <numbers>
#include <optional>
#include <cstring>
#include <string>
#include <vector>

#include "alloc_counter.hpp"
#include "servoloop/core/error.hpp"
#include "servoloop/daemon/config.hpp"
#include "servoloop/dynamics/model.hpp"
#include "servoloop/drivers/cia402_codec.hpp"
#include "servoloop/drivers/mit_codec.hpp"
#include "servoloop/drivers/odrive_codec.hpp"
#include "servoloop/sim/simulated_cia402_drive.hpp"
#include "servoloop/sim/simulated_odrive_axis.hpp"
#include "sim_rig.hpp"

namespace servoloop {
namespace {

namespace mit = drivers::mit;
namespace od = drivers::odrive;
using test::LockstepDaemon;

constexpr auto kEnableTimeout = std::chrono::milliseconds(5000);

// mit1 on can0; odrive3 and cia5 on can1; each joint's own controller table is `controller`
// (with its type), `extra` goes at the end (fault tables, ...).
std::string three_joints(const std::string& controller, const std::string& extra = "",
                         const std::string& trajectory = "max_velocity = 2.0\nmax_acceleration = 10.0\nmax_jerk = 200.0\n") {
  std::string t =
      "[loop]\nrate_hz = 1000\npriority = 0\nlock_memory = false\nfeedback_timeout_ms = 20\n"
      "[buses.can0]\ninterface = \"vcan0\"\n[buses.can1]\ninterface = \"vcan1\"\n";
  struct J {
    const char* name;
    const char* bus;
    const char* protocol;
    int node;
  };
  for (const J& j : {J{"mit1", "can0", "mit", 1}, J{"odrive3", "can1", "odrive", 3}, J{"cia5", "can1", "cia402", 5}}) {
    const std::string n = j.name, protocol = j.protocol;
    t += "[joints." + n + "]\nbus = \"" + j.bus + "\"\nprotocol = \"" + protocol + "\"\nnode_id = " +
         std::to_string(j.node) + "\n" + (protocol == "mit" ? "model = \"AK80-6\"\n" : "") +
         "position_limits = [-3.0, 3.0]\nvelocity_limit = 30.0\ntorque_limit = 3.0\n";
    t += "[joints." + n + ".drive]\ntimeout_ms = " + (protocol == "mit" ? "100" : "50") + "\n";
    std::string c = controller;
    // MIT needs its drive-side gains in the frame; the others keep their own here.
    if (protocol == "mit" && controller.find("drive_") != std::string::npos) {
      c += controller.find("drive_velocity") != std::string::npos ? "kd = [0.4]\n" : "kp = [20.0]\nkd = [0.6]\n";
    }
    t += "[joints." + n + ".controller]\n" + c;
    if (!trajectory.empty()) t += "[joints." + n + ".trajectory]\n" + trajectory;
  }
  return t + extra;
}

std::vector<std::string> three_motors() {
  const std::string plant = ",load_inertia=0.01,viscous=0.05,coulomb=0.05";
  return {"protocol=mit,bus=vcan0,id=1,model=AK80-6" + plant, "protocol=odrive,bus=vcan1,id=3,encoder_ms=1" + plant,
          "protocol=cia402,bus=vcan1,id=5" + plant};
}

// Gains for the ODrive joint's own cascade, tuned for the test load (its defaults are soft for it).
constexpr const char* kOdriveGains = "kp = [8.0]\nkd = [0.1]\nki = [0.5]\n";

// `toml` with the ODrive joint's controller table given `gains`.
std::string with_odrive_gains(std::string toml, const std::string& gains) {
  const std::string table = "[joints.odrive3.controller]\n";
  const std::size_t at = toml.find('\n', toml.find(table) + table.size());  // after its type line
  return toml.insert(at + 1, gains);
}

std::string load_error(const std::string& toml) {
  try {
    (void)daemon::parse_config(toml);
  } catch (const servoloop::ConfigError& e) {
    return e.what();
  }
  return "";
}

float f32_at(const can::Frame& f, std::size_t offset) {
  float v = 0;
  std::memcpy(&v, f.data.data() + offset, 4);
  return v;
}

// The last frame the daemon sent on `bus` with `id`.
const can::Frame* last_sent(const test::SimBus& bus, std::uint32_t id) {
  const auto sent = bus.sent();
  for (auto it = sent.rbegin(); it != sent.rend(); ++it) {
    if (!it->extended && !it->rtr && it->id == id) return &*it;
  }
  return nullptr;
}

std::optional<mit::Command> last_mit_command(const test::SimBus& bus) {
  const can::Frame* f = last_sent(bus, 1);
  if (f == nullptr) return std::nullopt;
  return mit::decode_command(*mit::model_limits("AK80-6"), f->payload());
}

TEST(DriveModes, EveryProtocolFollowsAPositionTargetWithItsOwnLoop) {
  LockstepDaemon d(three_joints("type = \"drive_position\"\n"), three_motors());
  d.runtime.enable(kEnableTimeout);
  for (const char* j : {"mit1", "odrive3", "cia5"}) ASSERT_EQ(d.runtime.set_setpoint(j, 1.0, 0.0, 0.0), "");
  d.tick(4000);  // the ODrive on its default gains (soft for this load) overshoots and settles in ~3.5 s
  ASSERT_EQ(d.status().fault.reason, rt::FaultReason::kNone) << rt::to_string(d.status().fault.reason);
  EXPECT_NEAR(d.rig.drive("can0", 1).position_rad(), 1.0, 0.05);
  EXPECT_NEAR(d.rig.drive("can1", 3).position_rad(), 1.0, 0.01);
  EXPECT_NEAR(d.rig.drive("can1", 5).position_rad(), 1.0, 0.01);
  // The frames are the modes' own: MIT p_des with the configured gains, ODrive Set_Input_Pos,
  // CiA 402 CSP (6061h = 8) with its target in RPDO1 and the offsets in RPDO2.
  const auto m = last_mit_command(d.rig.bus("can0"));
  ASSERT_TRUE(m);
  EXPECT_NEAR(m->position_rad, 1.0, 0.001);
  EXPECT_NEAR(m->kp_nm_per_rad, 20.0, 0.13);  // 12-bit field over 0..500
  EXPECT_NEAR(m->kd_nm_s_per_rad, 0.6, 0.003);
  const can::Frame* pos = last_sent(d.rig.bus("can1"), od::can_id(3, od::Cmd::kSetInputPos));
  ASSERT_NE(pos, nullptr);
  EXPECT_NEAR(f32_at(*pos, 0) * 2.0 * std::numbers::pi, 1.0, 1e-6) << "input_pos [turn], gear 1";
  EXPECT_EQ(d.rig.bus("can1").count_sent([](const can::Frame& f) { return f.id == od::can_id(3, od::Cmd::kSetInputTorque); }),
            0u);
  auto& cia = dynamic_cast<sim::SimulatedCia402Drive&>(d.rig.drive("can1", 5));
  EXPECT_EQ(cia.object(0x6061, 0), 8u) << "cyclic synchronous position";
  EXPECT_NE(last_sent(d.rig.bus("can1"), 0x300 + 5), nullptr) << "RPDO2: velocity and torque offsets";
  auto& axis = dynamic_cast<sim::SimulatedOdriveAxis&>(d.rig.drive("can1", 3));
  EXPECT_EQ(axis.live_params().pos_gain, axis.params().pos_gain) << "no kp/kd: the axis keeps its own gains";
}

// During the move the setpoint's velocity goes along as the drive's velocity feedforward.
TEST(DriveModes, TheSetpointsVelocityIsSentAsFeedforward) {
  LockstepDaemon d(three_joints("type = \"drive_position\"\n"), three_motors());
  d.runtime.enable(kEnableTimeout);
  ASSERT_EQ(d.runtime.set_setpoint("odrive3", 2.0, 0.0, 0.0), "");
  ASSERT_EQ(d.runtime.set_setpoint("cia5", 2.0, 0.0, 0.0), "");
  d.tick(600);  // cruising at max_velocity = 2 rad/s
  const can::Frame* pos = last_sent(d.rig.bus("can1"), od::can_id(3, od::Cmd::kSetInputPos));
  ASSERT_NE(pos, nullptr);
  const double vel_ff_turns_s = static_cast<std::int16_t>(pos->data[4] | (pos->data[5] << 8)) * 0.001;
  EXPECT_NEAR(vel_ff_turns_s * 2.0 * std::numbers::pi, 2.0, 0.01);
  const can::Frame* rpdo2 = last_sent(d.rig.bus("can1"), 0x300 + 5);
  ASSERT_NE(rpdo2, nullptr);
  std::int32_t v_off = 0;
  std::memcpy(&v_off, rpdo2->data.data(), 4);
  auto& cia = dynamic_cast<sim::SimulatedCia402Drive&>(d.rig.drive("can1", 5));
  EXPECT_NEAR(cia.scaling().velocity_from_drive(v_off), 2.0, 0.01) << "60B1h";
}

TEST(DriveModes, OdriveGainsAreSetAtEnableAsTheCascadesEquivalentOfKpKd) {
  LockstepDaemon d(with_odrive_gains(three_joints("type = \"drive_position\"\n"), kOdriveGains), three_motors());
  d.runtime.enable(kEnableTimeout);
  const can::Frame* pg = last_sent(d.rig.bus("can1"), od::can_id(3, od::Cmd::kSetPosGain));
  const can::Frame* vg = last_sent(d.rig.bus("can1"), od::can_id(3, od::Cmd::kSetVelGains));
  ASSERT_NE(pg, nullptr);
  ASSERT_NE(vg, nullptr);
  EXPECT_FLOAT_EQ(f32_at(*pg, 0), 80.0F) << "pos_gain = kp / kd [(turn/s)/turn]";
  EXPECT_FLOAT_EQ(f32_at(*vg, 0), static_cast<float>(0.1 * 2.0 * std::numbers::pi)) << "vel_gain = kd 2 pi / gear^2";
  EXPECT_FLOAT_EQ(f32_at(*vg, 4), static_cast<float>(0.5 * 2.0 * std::numbers::pi));
  auto& axis = dynamic_cast<sim::SimulatedOdriveAxis&>(d.rig.drive("can1", 3));
  EXPECT_FLOAT_EQ(axis.live_params().pos_gain, 80.0F) << "the axis took them before closing the loop";
  // Set-up wrote them over their endpoints (firmware 0.6.10's ids 384..386) and read them back.
  std::string checks;
  for (const std::string& c : d.runtime.drive_checks()) checks += c + "\n";
  EXPECT_NE(checks.find("odrive3 (odrive node 3 on bus can1): drive timeout axis watchdog"), std::string::npos) << checks;
  EXPECT_NE(checks.find("controller gains pos_gain 80.000000 vel_gain 0.628319 vel_integrator_gain 3.141593 written "
                        "and read back"),
            std::string::npos)
      << checks;
  ASSERT_EQ(d.runtime.set_setpoint("odrive3", 0.5, 0.0, 0.0), "");
  d.tick(1500);
  EXPECT_NEAR(d.rig.drive("can1", 3).position_rad(), 0.5, 0.01);
}

// Gain endpoint ids the axis does not know (another firmware's, mistyped) stop the set-up naming
// the id, and the drives are disabled: the daemon never runs gains it could not confirm.
TEST(DriveModes, AGainEndpointTheAxisDoesNotAnswerStopsTheSetUp) {
  std::string toml = with_odrive_gains(three_joints("type = \"drive_position\"\n"), kOdriveGains);
  const std::string drive = "[joints.odrive3.drive]\n";
  toml.insert(toml.find(drive) + drive.size(), "pos_gain_endpoint = 999\n");
  LockstepDaemon d(toml, three_motors());
  std::string message;
  try {
    d.runtime.enable(kEnableTimeout);
  } catch (const servoloop::TimeoutError& e) {
    message = e.what();
  }
  EXPECT_NE(message.find("endpoint 999"), std::string::npos) << message;
  EXPECT_FALSE(d.rig.drive("can1", 3).enabled());
}

// Velocity mode follows the client's velocity; the supervised position is its integral.
TEST(DriveModes, VelocityModeFollowsTheClientsVelocityAndIntegratesItForSupervision) {
  LockstepDaemon d(with_odrive_gains(three_joints("type = \"drive_velocity\"\n", "", ""), "kd = [0.1]\nki = [0.5]\n"),
                   three_motors());
  d.runtime.enable(kEnableTimeout);
  const double start = d.rig.drive("can1", 5).position_rad();
  for (const char* j : {"mit1", "odrive3", "cia5"}) ASSERT_EQ(d.runtime.set_setpoint(j, 0.0, 1.5, 0.0), "");
  d.tick(1000);
  ASSERT_EQ(d.status().fault.reason, rt::FaultReason::kNone) << rt::to_string(d.status().fault.reason);
  // MIT's velocity mode is a damper about v_des, kd (v_des - v) = viscous v + coulomb at steady
  // state: it droops to (0.4 * 1.5 - 0.05) / (0.4 + 0.05) = 1.22 rad/s. The others integrate.
  EXPECT_NEAR(d.rig.drive("can0", 1).velocity_rad_s(), (0.4 * 1.5 - 0.05) / (0.4 + 0.05), 0.05);
  EXPECT_NEAR(d.rig.drive("can1", 3).velocity_rad_s(), 1.5, 0.02);
  EXPECT_NEAR(d.rig.drive("can1", 5).velocity_rad_s(), 1.5, 0.02);
  const double supervised = d.status().last.joints[2].setpoint_rad;
  EXPECT_NEAR(supervised, start + 1.5 * 1.0, 0.01) << "the client's position 0 is not the target";
  EXPECT_LT(std::fabs(supervised - d.rig.drive("can1", 5).position_rad()), 0.1);
  auto& cia = dynamic_cast<sim::SimulatedCia402Drive&>(d.rig.drive("can1", 5));
  EXPECT_EQ(cia.object(0x6061, 0), 9u) << "cyclic synchronous velocity";
  const auto m = last_mit_command(d.rig.bus("can0"));
  ASSERT_TRUE(m);
  EXPECT_EQ(m->kp_nm_per_rad, 0.0);
  EXPECT_NEAR(m->velocity_rad_s, 1.5, 2 * 76.0 / 4095) << "one step of AK80-6's 12-bit v_des field";
  const can::Frame* vel = last_sent(d.rig.bus("can1"), od::can_id(3, od::Cmd::kSetInputVel));
  ASSERT_NE(vel, nullptr);
  EXPECT_NEAR(f32_at(*vel, 0) * 2.0 * std::numbers::pi, 1.5, 1e-5) << "Set_Input_Vel [turn/s]";
  EXPECT_EQ(last_sent(d.rig.bus("can1"), od::can_id(3, od::Cmd::kSetInputPos)), nullptr);
}

// A velocity-mode joint that cannot turn (friction beyond any torque it has) falls behind the
// integral of its velocity: the following error latches, as for a position target.
TEST(DriveModes, ABlockedVelocityModeJointIsAFollowingError) {
  std::vector<std::string> motors = three_motors();
  motors[2] = "protocol=cia402,bus=vcan1,id=5,load_inertia=0.01,coulomb=100";
  LockstepDaemon d(with_odrive_gains(three_joints("type = \"drive_velocity\"\n", "", ""), "kd = [0.1]\nki = [0.5]\n"),
                   motors);
  d.runtime.enable(kEnableTimeout);
  ASSERT_EQ(d.runtime.set_setpoint("cia5", 0.0, 1.5, 0.0), "");
  d.tick(3000);  // 1 rad behind after ~0.7 s, for following_error_ms = 500
  const rt::LoopStatus s = d.status();
  EXPECT_EQ(s.fault.reason, rt::FaultReason::kFollowingError) << rt::to_string(s.fault.reason);
  EXPECT_EQ(s.fault.joint, 2);
  EXPECT_LT(std::fabs(d.rig.drive("can1", 5).position_rad()), 0.01) << "it never moved";
}

// hold: a drive following a position target is sent the position where the fault latched;
// damp: the position it is at (its own velocity loop brakes); neither seeks position 0.
TEST(DriveModes, HoldAndDampInPositionModeNeverSeekZero) {
  const std::string extra = "[joints.odrive3.fault]\nreaction = \"hold\"\n[joints.cia5.fault]\nreaction = \"damp\"\n";
  LockstepDaemon d(with_odrive_gains(three_joints("type = \"drive_position\"\n", extra), kOdriveGains), three_motors());
  d.runtime.enable(kEnableTimeout);
  for (const char* j : {"odrive3", "cia5"}) ASSERT_EQ(d.runtime.set_setpoint(j, 1.5, 0.0, 0.0), "");
  d.tick(500);  // on the way
  const double odrive_at = d.rig.drive("can1", 3).position_rad();
  ASSERT_GT(odrive_at, 0.3);
  d.runtime.loop().request_stop();  // the stop runs each joint's reaction until it is at rest
  d.tick(400);
  EXPECT_NEAR(d.rig.drive("can1", 3).position_rad(), odrive_at, 0.05) << "held near where the stop came";
  EXPECT_GT(d.rig.drive("can1", 5).position_rad(), 0.3) << "braked where it was, not driven back to 0";
  EXPECT_FALSE(d.rig.drive("can1", 3).enabled());
  EXPECT_FALSE(d.rig.drive("can1", 5).enabled());
}

TEST(DriveModes, WhatADriveCannotCarryIsRefusedAtLoadWithTheKey) {
  auto with = [](const std::string& from, const std::string& to, std::string toml) {
    toml.replace(toml.find(from), from.size(), to);
    return toml;
  };
  const std::string base = three_joints("type = \"drive_position\"\n");
  // MIT: the model's kp field is 0..500.
  EXPECT_NE(load_error(with("kp = [20.0]", "kp = [600.0]", base)).find("joints.mit1.controller.kp: joint \"mit1\" (mit): 600 N m/rad is beyond AK80-6's kp field (0..500"),
            std::string::npos)
      << load_error(with("kp = [20.0]", "kp = [600.0]", base));
  EXPECT_NE(load_error(with("kp = [20.0]\n", "", base)).find("joints.mit1.controller.kp: joint \"mit1\" (mit): required > 0"),
            std::string::npos);
  // CiA 402 keeps its tuning.
  const std::string cia = "[joints.cia5.controller]\ntype = \"drive_position\"\n";
  EXPECT_NE(load_error(with(cia, cia + "kd = [0.5]\n", base)).find("joints.cia5.controller.kd: joint \"cia5\" (cia402): must be 0"),
            std::string::npos);
  // ODrive: kp needs kd; Torque_FF is int16 x 0.001 N m at the motor.
  const std::string od = "[joints.odrive3.controller]\ntype = \"drive_position\"\n";
  EXPECT_NE(load_error(with(od, od + "kp = [5.0]\n", base)).find("joints.odrive3.controller.kd"), std::string::npos);
  const std::string big = with("node_id = 3\nposition_limits = [-3.0, 3.0]\nvelocity_limit = 30.0\ntorque_limit = 3.0",
                               "node_id = 3\nposition_limits = [-3.0, 3.0]\nvelocity_limit = 30.0\ntorque_limit = 40.0", base);
  EXPECT_NE(load_error(big).find("joints.odrive3.torque_limit: 40 N m is 40 N m at the motor, beyond Set_Input_Pos's Torque_FF"),
            std::string::npos)
      << load_error(big);
  // A target-following drive cannot be told zero torque; hold needs a position target.
  EXPECT_NE(load_error(base + "[joints.odrive3.fault]\nreaction = \"zero_torque\"\n").find("joints.odrive3.fault.reaction"),
            std::string::npos);
  const std::string vel = three_joints("type = \"drive_velocity\"\n", "[joints.cia5.fault]\nreaction = \"hold\"\n", "");
  EXPECT_NE(load_error(vel).find("joints.cia5.fault.reaction: expected a reaction the joint's drive can carry out, found \"hold\""),
            std::string::npos)
      << load_error(vel);
  EXPECT_EQ(load_error(base + "[joints.odrive3.fault]\nreaction = \"hold\"\n"), "") << "hold with the drive's own gains";
  EXPECT_NE(load_error(three_joints("type = \"pid\"\nkp = 10.0\n", "[joints.odrive3.fault]\nreaction = \"hold\"\n"))
                .find("(\"hold\" needs a drive that follows a position: controller type \"drive_position\")"),
            std::string::npos);
  // The model feedforwards need the URDF.
  EXPECT_NE(load_error(with(od, od + "feedforward = \"gravity\"\n", base)).find("joints.odrive3.controller.urdf: required with feedforward = \"gravity\""),
            std::string::npos);
}


// --- the planar2 arm: host torque PID against drive-side position control -------------------

// The planar2 URDF arm (tests/data/urdf) as one rigid-body plant under gravity along -y, its two
// joints AK10-9 drives, hanging down at rest; `controller` is the group's controller table.
std::string arm_config(const std::string& controller) {
  std::string t = "[loop]\nrate_hz = 1000\npriority = 0\nlock_memory = false\nfeedback_timeout_ms = 50\n"
                  "[buses.can0]\ninterface = \"vcan0\"\n";
  int node = 1;
  for (const char* name : {"shoulder", "elbow"}) {
    const std::string n = name;
    t += "[joints." + n + "]\nbus = \"can0\"\nprotocol = \"mit\"\nnode_id = " + std::to_string(node++) +
         "\nmodel = \"AK10-9\"\nposition_limits = [-3.14, 3.14]\nvelocity_limit = 20.0\ntorque_limit = 60.0\n"
         "[joints." + n + ".drive]\ntimeout_ms = 100\n[joints." + n + ".trajectory]\n"
         "max_velocity = 1.5\nmax_acceleration = 6.0\nmax_jerk = 60.0\n";
    if (controller.find("\"pid\"") != std::string::npos) t += "[joints." + n + ".controller]\n" + controller;
  }
  if (controller.find("\"pid\"") == std::string::npos) {
    t += "[groups.arm]\njoints = [\"shoulder\", \"elbow\"]\n[groups.arm.controller]\n" + controller +
         "urdf = \"" + std::string(SERVOLOOP_TEST_DATA) + "/urdf/planar2.urdf\"\ngravity = [0.0, -9.81, 0.0]\n";
  }
  return t;
}

test::SimRig::Robot planar2_arm() {
  dynamics::Model model = dynamics::Model::from_urdf_file(std::string(SERVOLOOP_TEST_DATA) + "/urdf/planar2.urdf");
  model.set_gravity(dynamics::Vector3(0.0, -9.81, 0.0));
  Eigen::VectorXd hanging(2);
  hanging << -std::numbers::pi / 2, 0.0;
  return {"vcan0", std::move(model), 0.5, "AK10-9", {1, 2}, hanging};
}

struct Tracking {
  double max_error_rad = 0.0;    // largest |setpoint - position| of either joint during the move
  double final_error_rad = 0.0;  // largest |target - position| at rest, 10 s after the start
};

// Lift from hanging down by (1.0, 0.6) rad along the jerk-limited setpoint; error on the joints.
// With SERVOLOOP_TRACE_DIR set, each run's samples go to <dir>/planar2-<name>.csv
// (tools/plot_control_modes.py draws docs/img/control_modes_planar2.png from them).
Tracking track_lift(const std::string& name, const std::string& controller) {
  std::FILE* trace = nullptr;
  if (const char* dir = std::getenv("SERVOLOOP_TRACE_DIR")) {
    std::string path = dir;
    path += "/planar2-";
    path += name;
    path += ".csv";
    trace = std::fopen(path.c_str(), "w");
    if (trace != nullptr) std::fputs("t_s,shoulder_setpoint,shoulder_position,elbow_setpoint,elbow_position\n", trace);
  }
  LockstepDaemon d(arm_config(controller), planar2_arm(), daemon::ParseOptions{});
  d.runtime.enable(kEnableTimeout);
  d.tick(200);  // settle where it hangs
  const double q0[2] = {d.rig.drive("can0", 1).position_rad(), d.rig.drive("can0", 2).position_rad()};
  const double target[2] = {q0[0] + 1.0, q0[1] + 0.6};
  EXPECT_EQ(d.runtime.set_setpoint("shoulder", target[0], 0.0, 0.0), "");
  EXPECT_EQ(d.runtime.set_setpoint("elbow", target[1], 0.0, 0.0), "");
  Tracking t;
  for (int k = 0; k < 2500; ++k) {
    d.tick();
    const rt::TelemetryRecord r = d.status().last;
    if (trace != nullptr) {
      std::fprintf(trace, "%.3f,%.6f,%.6f,%.6f,%.6f\n", 1e-3 * k, r.joints[0].setpoint_rad, r.joints[0].position_rad,
                   r.joints[1].setpoint_rad, r.joints[1].position_rad);
    }
    for (std::size_t j = 0; j < 2; ++j) {
      t.max_error_rad = std::max(t.max_error_rad, std::fabs(r.joints[j].setpoint_rad - r.joints[j].position_rad));
    }
  }
  // The PD is lightly damped on this arm (kd is capped by AK10-9's 0..5 field; zeta ~ 0.07 at
  // the shoulder): what the move excites rings down over seconds before the final error shows.
  if (trace != nullptr) std::fclose(trace);
  d.tick(7500);
  EXPECT_EQ(d.status().fault.reason, rt::FaultReason::kNone) << rt::to_string(d.status().fault.reason);
  for (std::size_t j = 0; j < 2; ++j) {
    t.final_error_rad = std::max(t.final_error_rad, std::fabs(target[j] - d.rig.drive("can0", static_cast<std::uint32_t>(j + 1)).position_rad()));
  }
  return t;
}

// The assembled daemon's cycles under drive_position with the inverse-dynamics feedforward (an
// RNEA pass per cycle in the loop) allocate nothing.
TEST(DriveModes, InverseDynamicsFeedforwardCyclesAllocateNothing) {
  LockstepDaemon d(arm_config("type = \"drive_position\"\nfeedforward = \"inverse_dynamics\"\nkp = [200.0, 200.0]\n"
                              "kd = [4.0, 4.0]\n"),
                   planar2_arm(), daemon::ParseOptions{});
  d.runtime.enable(kEnableTimeout);
  ASSERT_EQ(d.runtime.set_setpoint("shoulder", -1.0, 0.0, 0.0), "");
  d.tick(20);
  test::AllocationGuard guard;
  d.tick(500);
  EXPECT_EQ(guard.count(), 0u);
  EXPECT_EQ(d.status().fault.reason, rt::FaultReason::kNone);
}

// Same gains everywhere: the host PID closes them across the bus at 1 kHz; drive_position hands
// them to the actuator's own loop and adds the model's feedforward. The numbers go in
// docs/control-modes.md ("Tracking on the planar2 arm"), from this test's output.
TEST(DriveModes, ArmTracksAJerkLimitedLiftBetterWithInverseDynamicsFeedforward) {
  const Tracking pid = track_lift("host_pid", "type = \"pid\"\nkp = 200.0\nkd = 4.0\n");
  const std::string gains = "kp = [200.0, 200.0]\nkd = [4.0, 4.0]\n";
  const Tracking none = track_lift("none", "type = \"drive_position\"\n" + gains);
  const Tracking gravity = track_lift("gravity", "type = \"drive_position\"\nfeedforward = \"gravity\"\n" + gains);
  const Tracking full = track_lift("inverse_dynamics", "type = \"drive_position\"\nfeedforward = \"inverse_dynamics\"\n" + gains);
  for (const auto& [name, t] : {std::pair{"host pid", pid}, std::pair{"drive_position none", none},
                                std::pair{"drive_position gravity", gravity},
                                std::pair{"drive_position inverse_dynamics", full}}) {
    std::printf("planar2 lift, %-32s max tracking error %.4f rad, final error %.4f rad\n", name, t.max_error_rad,
                t.final_error_rad);
  }
  EXPECT_LT(gravity.max_error_rad, none.max_error_rad);
  EXPECT_LT(full.max_error_rad, 0.5 * none.max_error_rad) << "the margin docs/control-modes.md states";
  EXPECT_LT(full.max_error_rad, gravity.max_error_rad);
  EXPECT_LT(full.final_error_rad, 0.01);
  EXPECT_LT(gravity.final_error_rad, 0.01);
  EXPECT_GT(none.final_error_rad, 0.05) << "without feedforward the PD alone sags under the arm's weight";
}
}  // namespace
}  // namespace servoloop
