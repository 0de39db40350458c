// Runtime without SocketCAN: config text -> parse_config -> Runtime on SimBuses (sim_rig.hpp) ->
// enable (CiA 402 set-up over SDO included) -> the loop in lockstep or on its own thread -> stop,
// with the frames on each bus counted and the simulated drives' state checked.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <limits>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "alloc_counter.hpp"
#include "servoloop/core/error.hpp"
#include "servoloop/core/time.hpp"
#include "servoloop/daemon/config.hpp"
#include "servoloop/daemon/runtime.hpp"
#include "servoloop/drivers/cia402_codec.hpp"
#include "servoloop/sim/simulated_cia402_drive.hpp"
#include "servoloop/sim/simulated_mit_drive.hpp"
#include "sim_rig.hpp"

namespace {

using namespace servoloop;
using test::LockstepDaemon;
using test::SimBus;
namespace wire = test::wire;
using drivers::mit::MitSpecial;
using drivers::odrive::AxisState;

constexpr std::string_view kPlant = "load_inertia=0.01,viscous=0.05,coulomb=0.05";

std::string loop_table(int rate_hz = 1000, int feedback_timeout_ms = 50) {
  return "[loop]\nrate_hz = " + std::to_string(rate_hz) + "\npriority = 0\nlock_memory = false\nfeedback_timeout_ms = " +
         std::to_string(feedback_timeout_ms) + "\n";
}

// An MIT drive's own command timeout cannot be read over CAN: the config states the simulated
// drive's (its default, 100 ms), unless the test's own drive table does.
std::string mit_timeout(const std::string& name, const std::string& protocol, const std::string& extra) {
  if (protocol != "mit" || extra.find(".drive]") != std::string::npos) return "";
  return "[joints." + name + ".drive]\ntimeout_ms = 100\n";
}

// A joint under a PD (no integral: the steady-state error is Coulomb friction / kp = 2 mrad).
std::string joint_table(const std::string& name, const std::string& bus, const std::string& protocol, int node,
                        const std::string& extra = "") {
  return "[joints." + name + "]\nbus = \"" + bus + "\"\nprotocol = \"" + protocol + "\"\nnode_id = " +
         std::to_string(node) + "\n" + (protocol == "mit" ? "model = \"AK80-6\"\n" : "") +
         "position_limits = [-3.0, 3.0]\nvelocity_limit = 30.0\ntorque_limit = 3.0\n" + extra + "[joints." + name +
         ".controller]\ntype = \"pid\"\nkp = 25.0\nkd = 1.2\n" + mit_timeout(name, protocol, extra);
}

std::string sim_spec(const std::string& protocol, const std::string& iface, int node, const std::string& extra = "") {
  std::string s = "protocol=" + protocol + ",bus=" + iface + ",id=" + std::to_string(node) + "," + std::string(kPlant);
  if (protocol == "mit") s += ",model=AK80-6";
  // One encoder estimate per control period (1 kHz) unless extra says otherwise.
  if (protocol == "odrive" && extra.find("encoder_ms=") == std::string::npos) s += ",encoder_ms=1";
  return s + extra;
}

// mit1 on can0 (vcan0); odrive3 and cia5 on can1 (vcan1), as tests/vcan/test_mixed_protocols.py.
std::string mixed_config() {
  return loop_table() + "[buses.can0]\ninterface = \"vcan0\"\n[buses.can1]\ninterface = \"vcan1\"\n" +
         joint_table("mit1", "can0", "mit", 1) + joint_table("odrive3", "can1", "odrive", 3) +
         joint_table("cia5", "can1", "cia402", 5, "[joints.cia5.drive]\nheartbeat_ms = 50\n");
}
std::vector<std::string> mixed_specs() {
  return {sim_spec("mit", "vcan0", 1), sim_spec("odrive", "vcan1", 3), sim_spec("cia402", "vcan1", 5)};
}

constexpr auto kEnableTimeout = std::chrono::milliseconds(5000);

// --- enable and move, one protocol at a time ---------------------------------------------------

struct ProtocolCase {
  const char* protocol;
  int node;
};

class RuntimeProtocol : public ::testing::TestWithParam<ProtocolCase> {};

TEST_P(RuntimeProtocol, EnablesHoldsThePositionAndMovesTheJointToASetpoint) {
  const auto [protocol, node] = GetParam();
  const std::string p = protocol;
  const std::string extra = p == "cia402" ? "[joints.j.drive]\nheartbeat_ms = 50\n" : "";
  LockstepDaemon d(loop_table() + "[buses.can0]\ninterface = \"vcan0\"\n" + joint_table("j", "can0", p, node, extra),
                   {sim_spec(p, "vcan0", node, ",position=0.2")});
  sim::SimulatedDrive& sim_drive = d.rig.drive("can0", static_cast<std::uint32_t>(node));
  ASSERT_FALSE(sim_drive.enabled());
  d.runtime.enable(kEnableTimeout);
  EXPECT_TRUE(sim_drive.enabled()) << p;
  // initial_setpoint left out = hold where the drive is.
  EXPECT_NEAR(d.setpoint(0).position_rad, 0.2, 1e-3);
  EXPECT_EQ(d.setpoint(0).velocity_rad_s, 0.0);
  if (p == "cia402") {
    // The SDO set-up ran over the bus: heartbeat, cyclic synchronous torque, node operational.
    const auto& cia = dynamic_cast<const sim::SimulatedCia402Drive&>(sim_drive);
    EXPECT_EQ(cia.object(0x1017, 0), 50u);
    EXPECT_EQ(cia.object(0x6060, 0), static_cast<std::uint32_t>(drivers::cia402::Mode::kCyclicSyncTorque));
    EXPECT_EQ(cia.nmt_state(), drivers::canopen::NmtState::kOperational);
    EXPECT_GT(cia.counters().sdo_requests, 4u);
  }
  d.tick(100);
  EXPECT_EQ(d.status().last.state, rt::LoopState::kRunning);
  EXPECT_NEAR(sim_drive.position_rad(), 0.2, 0.01) << "holding";
  ASSERT_EQ(d.runtime.set_setpoint("j", 0.8, 0.0, 0.0), "");
  d.tick(300);
  const double midway = sim_drive.position_rad();
  EXPECT_GT(midway, 0.3) << "moving towards the setpoint";
  d.tick(3000);
  const rt::LoopStatus s = d.status();
  EXPECT_EQ(s.fault.reason, rt::FaultReason::kNone) << rt::to_string(s.fault.reason);
  EXPECT_EQ(s.last.state, rt::LoopState::kRunning);
  EXPECT_NEAR(sim_drive.position_rad(), 0.8, 0.01);
  EXPECT_LT(std::fabs(sim_drive.velocity_rad_s()), 0.05);
  EXPECT_NEAR(s.last.joints[0].position_rad, sim_drive.position_rad(), 2e-3) << "what the daemon reports";
  EXPECT_EQ(s.last.joints[0].setpoint_rad, 0.8);
  EXPECT_EQ(s.rx_malformed, 0u);
  EXPECT_EQ(s.tx_failed, 0u);
  EXPECT_EQ(d.rig.bus("can0").log_dropped(), 0u);
  // CiA 402 latches RPDOs on SYNC: the loop sends one per cycle on its bus, and only there.
  const std::size_t syncs = d.rig.bus("can0").count_sent(wire::is_sync);
  if (p == "cia402") {
    EXPECT_GT(syncs, 3400u) << "the cycles' and enable's";
    EXPECT_EQ(s.buses[0].sync_frames, 3400u) << "the cycles'";
  } else {
    EXPECT_EQ(syncs, 0u);
    EXPECT_EQ(s.buses[0].sync_frames, 0u);
  }
}

INSTANTIATE_TEST_SUITE_P(Protocols, RuntimeProtocol,
                         ::testing::Values(ProtocolCase{"mit", 1}, ProtocolCase{"odrive", 3},
                                           ProtocolCase{"cia402", 5}),
                         [](const auto& tp) { return std::string(tp.param.protocol); });

// --- every protocol at once ------------------------------------------------------------------

TEST(Runtime, EnablesMitOdriveAndCia402JointsOnTwoBusesAndSyncsOnlyTheCia402Bus) {
  LockstepDaemon d(mixed_config(), mixed_specs());
  d.runtime.enable(kEnableTimeout);
  EXPECT_TRUE(d.rig.drive("can0", 1).enabled());
  EXPECT_TRUE(d.rig.drive("can1", 3).enabled());
  EXPECT_TRUE(d.rig.drive("can1", 5).enabled());
  const double targets[] = {0.4, -0.6, 0.8};
  const char* names[] = {"mit1", "odrive3", "cia5"};
  for (int i = 0; i < 3; ++i) ASSERT_EQ(d.runtime.set_setpoint(names[i], targets[i], 0.0, 0.0), "");
  d.rig.clear_sent();
  d.tick(3000);
  const rt::LoopStatus s = d.status();
  EXPECT_EQ(s.fault.reason, rt::FaultReason::kNone) << rt::to_string(s.fault.reason);
  EXPECT_NEAR(d.rig.drive("can0", 1).position_rad(), targets[0], 0.01);
  EXPECT_NEAR(d.rig.drive("can1", 3).position_rad(), targets[1], 0.01);
  EXPECT_NEAR(d.rig.drive("can1", 5).position_rad(), targets[2], 0.01);
  EXPECT_EQ(d.rig.bus("can0").count_sent(wire::is_sync), 0u);
  EXPECT_EQ(d.rig.bus("can1").count_sent(wire::is_sync), 3000u) << "one SYNC per cycle";
  EXPECT_EQ(s.buses[0].sync_frames, 0u);
  EXPECT_EQ(s.buses[1].sync_frames, 3000u);
  EXPECT_EQ(s.bus_count, 2u);
}

// --- enable timeout --------------------------------------------------------------------------

TEST(Runtime, EnableTimeoutNamesTheSilentJointAndSendsEveryDriveItsDisableFrames) {
  // shoulder (mit node 1) answers; elbow (mit node 2, same bus) has no simulated drive. MIT drives
  // have nothing to set up, so the silence shows in the enable rounds.
  LockstepDaemon d(loop_table() + "[buses.can0]\ninterface = \"vcan0\"\n" + joint_table("shoulder", "can0", "mit", 1) +
                       joint_table("elbow", "can0", "mit", 2),
                   {sim_spec("mit", "vcan0", 1)});
  SimBus& bus = d.rig.bus("can0");
  std::string message;
  const auto t0 = std::chrono::steady_clock::now();
  try {
    d.runtime.enable(std::chrono::milliseconds(300));
    ADD_FAILURE() << "enable succeeded without the elbow";
  } catch (const TimeoutError& e) {
    message = e.what();
  }
  EXPECT_GE(std::chrono::steady_clock::now() - t0, std::chrono::milliseconds(300)) << "waited the whole timeout";
  EXPECT_NE(message.find("no reply within 300 ms from: elbow (mit node 2 on bus can0)"), std::string::npos)
      << message;
  EXPECT_EQ(message.find("shoulder"), std::string::npos) << "shoulder answered: " << message;
  // Enable rounds repeat only for the drive that has not answered.
  auto enters = [&](std::uint32_t node) {
    return bus.count_sent([node](const can::Frame& f) { return wire::is_mit_special(f, node, MitSpecial::kEnterMotorMode); });
  };
  EXPECT_EQ(enters(1), 1u);
  EXPECT_GE(enters(2), 3u) << "one per 10 ms round for 300 ms";
  // Meanwhile the drive that answered hears its resting command (zero torque) every round, so
  // that its own command timeout does not trip while it waits for the others.
  const std::size_t resting = bus.count_sent([](const can::Frame& f) {
    if (f.id != 1) return false;
    for (const MitSpecial s : {MitSpecial::kEnterMotorMode, MitSpecial::kExitMotorMode, MitSpecial::kSetZero}) {
      if (wire::is_mit_special(f, 1, s)) return false;
    }
    const auto c = drivers::mit::decode_command(*drivers::mit::model_limits("AK80-6"), f.payload());
    return c && c->kp_nm_per_rad == 0.0 && c->kd_nm_s_per_rad == 0.0 && std::fabs(c->torque_nm) < 0.01;
  });
  EXPECT_GE(resting, 3u) << "one per 10 ms round while elbow is waited for";
  // Then every drive, the one that answered included, is sent its disable frames, exactly once.
  auto exits = [&](std::uint32_t node) {
    return bus.count_sent([node](const can::Frame& f) { return wire::is_mit_special(f, node, MitSpecial::kExitMotorMode); });
  };
  EXPECT_EQ(exits(1), 1u);
  EXPECT_EQ(exits(2), 1u);
  const auto sent = bus.sent();
  ASSERT_GE(sent.size(), 4u);
  EXPECT_TRUE(wire::is_mit_zero_command(sent[sent.size() - 4], 1, "AK80-6"));
  EXPECT_TRUE(wire::is_mit_special(sent[sent.size() - 3], 1, MitSpecial::kExitMotorMode));
  EXPECT_TRUE(wire::is_mit_special(sent[sent.size() - 1], 2, MitSpecial::kExitMotorMode));
  // The simulated MIT drive was enabled by the attempt and is disabled once it reads them.
  auto& mit = dynamic_cast<sim::SimulatedMitDrive&>(d.rig.drive("can0", 1));
  EXPECT_GE(mit.counters().enters, 1u);
  EXPECT_TRUE(mit.enabled()) << "until it reads them";
  d.rig.step(1'000'000);
  EXPECT_FALSE(mit.enabled());
  EXPECT_EQ(mit.counters().exits, 1u);
}

// A drive silent at set-up (an ODrive that never answers Get_Version): enable() fails before any
// drive got an enable frame, naming the node, and leaving the Runtime still disables them all.
TEST(Runtime, ASilentNodeAtSetUpFailsEnableBeforeAnyEnableFrame) {
  SimBus* bus = nullptr;
  {
    LockstepDaemon d(loop_table() + "[buses.can0]\ninterface = \"vcan0\"\n" + joint_table("shoulder", "can0", "mit", 1) +
                         joint_table("elbow", "can0", "odrive", 3),
                     {sim_spec("mit", "vcan0", 1)});
    bus = &d.rig.bus("can0");
    try {
      d.runtime.enable(std::chrono::milliseconds(300));
      ADD_FAILURE() << "enable succeeded without the odrive";
    } catch (const TimeoutError& e) {
      EXPECT_NE(std::string(e.what()).find("odrive node 3: no reply to Get_Version"), std::string::npos) << e.what();
    }
    EXPECT_EQ(bus->count_sent([](const can::Frame& f) { return wire::is_mit_special(f, 1, MitSpecial::kEnterMotorMode); }),
              0u);
    EXPECT_EQ(bus->count_sent([](const can::Frame& f) {
      return wire::is_odrive_axis_state(f, 3, AxisState::kClosedLoopControl);
    }),
              0u);
    EXPECT_EQ(bus->count_sent([](const can::Frame& f) { return wire::is_mit_special(f, 1, MitSpecial::kExitMotorMode); }),
              0u);
    d.runtime.stop();  // what ~Runtime does for a Runtime that began enable()
    EXPECT_EQ(bus->count_sent([](const can::Frame& f) { return wire::is_mit_special(f, 1, MitSpecial::kExitMotorMode); }),
              1u);
    EXPECT_EQ(bus->count_sent([](const can::Frame& f) { return wire::is_odrive_axis_state(f, 3, AxisState::kIdle); }), 1u);
  }
}

// --- stop ------------------------------------------------------------------------------------

TEST(Runtime, StopSendsEachDriveItsDisableFramesOnceAndTheSimulatedDrivesEndDisabled) {
  LockstepDaemon d(mixed_config(), mixed_specs());
  d.runtime.enable(kEnableTimeout);
  ASSERT_EQ(d.runtime.set_setpoint("mit1", 0.5, 0.0, 0.0), "");
  d.tick(200);
  ASSERT_TRUE(d.rig.drive("can0", 1).enabled());
  ASSERT_TRUE(d.rig.drive("can1", 3).enabled());
  ASSERT_TRUE(d.rig.drive("can1", 5).enabled());
  ASSERT_GT(std::fabs(d.rig.drive("can0", 1).torque_nm()), 0.0) << "mit1 is being driven";
  d.rig.clear_sent();
  d.runtime.stop();
  EXPECT_FALSE(d.runtime.running());
  // can0: the MIT drive's zero command, then exit motor mode; nothing else.
  const auto can0 = d.rig.bus("can0").sent();
  ASSERT_EQ(can0.size(), 2u);
  EXPECT_TRUE(wire::is_mit_zero_command(can0[0], 1, "AK80-6"));
  EXPECT_TRUE(wire::is_mit_special(can0[1], 1, MitSpecial::kExitMotorMode));
  // can1: ODrive to IDLE, the CiA 402 RPDO stepping out of Operation enabled, then one SYNC.
  const auto can1 = d.rig.bus("can1").sent();
  ASSERT_EQ(can1.size(), 3u);
  EXPECT_TRUE(wire::is_odrive_axis_state(can1[0], 3, AxisState::kIdle));
  EXPECT_TRUE(wire::is_cia402_rpdo1(can1[1], 5, drivers::cia402::cw::kSwitchOn)) << "disable operation";
  EXPECT_TRUE(wire::is_sync(can1[2]));
  d.rig.step(1'000'000);
  d.rig.step(10'000'000);
  for (auto [bus, node] : {std::pair{"can0", 1}, std::pair{"can1", 3}, std::pair{"can1", 5}}) {
    const sim::SimulatedDrive& sd = d.rig.drive(bus, static_cast<std::uint32_t>(node));
    EXPECT_FALSE(sd.enabled()) << sd.protocol();
    EXPECT_EQ(sd.torque_nm(), 0.0) << sd.protocol();
  }
}

// A bus the Runtime uses but does not own, so that what it sent outlives it.
class BorrowedBus final : public can::Bus {
 public:
  explicit BorrowedBus(can::Bus& bus) : bus_(bus) {}
  can::SendStatus send(const can::Frame& f) noexcept override { return bus_.send(f); }
  std::size_t send_batch(std::span<const can::Frame> f) noexcept override { return bus_.send_batch(f); }
  std::size_t receive(std::span<can::Frame> out) noexcept override { return bus_.receive(out); }
  bool wait_readable(std::int64_t timeout_ns) noexcept override { return bus_.wait_readable(timeout_ns); }
  can::BusCounters counters() const noexcept override { return bus_.counters(); }
  int last_error() const noexcept override { return bus_.last_error(); }
  can::BusHealth health() const noexcept override { return bus_.health(); }

 private:
  can::Bus& bus_;
};

TEST(Runtime, LeavingARuntimeAfterEnableWithoutStopDisablesTheDrives) {
  // What a start-up failure after enable does (say the socket cannot be bound): the exception
  // unwinds through ~Runtime, which must not leave the drives enabled.
  test::SimRig rig(mixed_specs());
  std::vector<std::unique_ptr<can::Bus>> kept;
  const daemon::BusFactory open = [&](const daemon::BusConfig& b) -> std::unique_ptr<can::Bus> {
    kept.push_back(rig.factory()(b));
    return std::make_unique<BorrowedBus>(*kept.back());
  };
  {
    daemon::Runtime runtime(daemon::parse_config(mixed_config()), open);
    runtime.enable(kEnableTimeout);
    ASSERT_TRUE(rig.drive("can0", 1).enabled());
    rig.clear_sent();
  }
  const auto can0 = rig.bus("can0").sent();
  ASSERT_EQ(can0.size(), 2u);
  EXPECT_TRUE(wire::is_mit_special(can0[1], 1, MitSpecial::kExitMotorMode));
  EXPECT_EQ(rig.bus("can1").sent().size(), 3u) << "odrive idle, cia402 disable operation, SYNC";
  rig.step(1'000'000);
  rig.step(10'000'000);
  for (auto [bus, node] : {std::pair{"can0", 1}, std::pair{"can1", 3}, std::pair{"can1", 5}}) {
    EXPECT_FALSE(rig.drive(bus, static_cast<std::uint32_t>(node)).enabled()) << bus << " " << node;
  }
}

TEST(Runtime, EmergencyFramesAreEachDrivesDisableFramesOnItsBusThenTheSync) {
  LockstepDaemon d(mixed_config(), mixed_specs());
  d.runtime.enable(kEnableTimeout);
  d.tick(50);
  const std::vector<daemon::EmergencyFrame> frames = d.runtime.emergency_frames();
  ASSERT_EQ(frames.size(), 5u);
  can::Bus* can0 = frames[0].bus;
  EXPECT_TRUE(wire::is_mit_zero_command(frames[0].frame, 1, "AK80-6"));
  EXPECT_TRUE(wire::is_mit_special(frames[1].frame, 1, MitSpecial::kExitMotorMode));
  EXPECT_EQ(frames[1].bus, can0);
  EXPECT_NE(frames[2].bus, can0);
  EXPECT_TRUE(wire::is_odrive_axis_state(frames[2].frame, 3, AxisState::kIdle));
  EXPECT_TRUE(wire::is_cia402_rpdo1(frames[3].frame, 5, drivers::cia402::cw::kSwitchOn)) << "disable operation";
  EXPECT_TRUE(wire::is_sync(frames[4].frame));
  EXPECT_EQ(frames[4].bus, frames[2].bus);
  d.runtime.stop();
}

TEST(Runtime, StopOfARunningControlThreadJoinsItAndDisablesTheDrives) {
  LockstepDaemon d(loop_table(500, 400) + "[buses.can0]\ninterface = \"vcan0\"\n[buses.can1]\ninterface = \"vcan1\"\n" +
                       joint_table("mit1", "can0", "mit", 1) + joint_table("odrive3", "can1", "odrive", 3) +
                       joint_table("cia5", "can1", "cia402", 5),
                   {sim_spec("mit", "vcan0", 1), sim_spec("odrive", "vcan1", 3, ",encoder_ms=2"),
                    sim_spec("cia402", "vcan1", 5)});
  d.runtime.enable(kEnableTimeout);
  ASSERT_EQ(d.runtime.set_setpoint("mit1", 0.5, 0.0, 0.0), "");
  ASSERT_EQ(d.runtime.set_setpoint("odrive3", -0.5, 0.0, 0.0), "");
  ASSERT_EQ(d.runtime.set_setpoint("cia5", 0.7, 0.0, 0.0), "");
  // From here until stop() the control thread owns the buses (and runs the drives on them).
  d.rig.bus("can0").serve_on_receive(true);
  d.rig.bus("can1").serve_on_receive(true);
  d.runtime.start();
  EXPECT_TRUE(d.runtime.running());
  auto settled = [&](const rt::LoopStatus& s) {
    return std::fabs(s.last.joints[0].position_rad - 0.5) < 0.02 && std::fabs(s.last.joints[1].position_rad + 0.5) < 0.02 &&
           std::fabs(s.last.joints[2].position_rad - 0.7) < 0.02;
  };
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(30);
  rt::LoopStatus s = d.status();
  while (!settled(s) && s.fault.reason == rt::FaultReason::kNone && std::chrono::steady_clock::now() < deadline) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
    s = d.status();
  }
  EXPECT_EQ(s.fault.reason, rt::FaultReason::kNone) << rt::to_string(s.fault.reason);
  EXPECT_TRUE(settled(s)) << s.last.joints[0].position_rad << " " << s.last.joints[1].position_rad << " "
                          << s.last.joints[2].position_rad;
  EXPECT_EQ(s.last.state, rt::LoopState::kRunning);
  EXPECT_GT(s.last.cycle, 10u);
  d.runtime.stop();
  EXPECT_FALSE(d.runtime.running());
  d.rig.bus("can0").serve_on_receive(false);
  d.rig.bus("can1").serve_on_receive(false);
  // The last frames on each bus are the stop sequence the control thread sent itself before it
  // ended: every drive's disable frames in each of loop.stop_cycles (3) cycles, nothing after.
  const auto can0 = d.rig.bus("can0").sent();
  // can1 also carries the daemon's CANopen heartbeat (0x700 + 127) every few cycles: set aside.
  std::vector<can::Frame> can1;
  for (const can::Frame& f : d.rig.bus("can1").sent()) {
    if (f.id != 0x77F) can1.push_back(f);
  }
  ASSERT_GE(can0.size(), 6u);
  ASSERT_GE(can1.size(), 9u);
  EXPECT_EQ(d.rig.bus("can0").log_dropped(), 0u);
  EXPECT_EQ(d.rig.bus("can1").log_dropped(), 0u);
  for (std::size_t k = 0; k < 3; ++k) {
    SCOPED_TRACE(k);
    const std::size_t m = can0.size() - 2 * (k + 1), c = can1.size() - 3 * (k + 1);
    EXPECT_TRUE(wire::is_mit_zero_command(can0[m], 1, "AK80-6"));
    EXPECT_TRUE(wire::is_mit_special(can0[m + 1], 1, MitSpecial::kExitMotorMode));
    EXPECT_TRUE(wire::is_odrive_axis_state(can1[c], 3, AxisState::kIdle));
    // CiA 402 steps down one state per cycle (disable operation, shutdown, disable voltage).
    const bool down = wire::is_cia402_rpdo1(can1[c + 1], 5, drivers::cia402::cw::kSwitchOn) ||
                      wire::is_cia402_rpdo1(can1[c + 1], 5, drivers::cia402::cw::kShutdown) ||
                      wire::is_cia402_rpdo1(can1[c + 1], 5, drivers::cia402::cw::kDisableVoltage);
    EXPECT_TRUE(down);
    EXPECT_TRUE(wire::is_sync(can1[c + 2]));
  }
  d.rig.step(1'000'000);
  d.rig.step(10'000'000);
  EXPECT_FALSE(d.rig.drive("can0", 1).enabled());
  EXPECT_FALSE(d.rig.drive("can1", 3).enabled());
  EXPECT_FALSE(d.rig.drive("can1", 5).enabled());
}

TEST(Runtime, AStalledControlThreadIsDisabledFromTheCheckingThread) {
  LockstepDaemon d(loop_table(1000, 500) + "stall_ms = 200\n[buses.can0]\ninterface = \"vcan0\"\n" +
                       joint_table("mit1", "can0", "mit", 1),
                   {sim_spec("mit", "vcan0", 1)});
  d.runtime.enable(kEnableTimeout);
  EXPECT_FALSE(d.runtime.check_liveness(monotonic_ns())) << "no control thread yet";
  ASSERT_EQ(d.runtime.set_setpoint("mit1", 0.5, 0.0, 0.0), "");
  test::SimBus& bus = d.rig.bus("can0");
  bus.serve_on_receive(true);
  d.runtime.start();
  // Each check as the socket thread does it; the test notes when it last saw the counter move
  // (read right after the check, so it sees what the check saw).
  std::uint64_t seen_cycle = d.status().last.cycle;
  std::int64_t seen_move_ns = monotonic_ns();
  auto check = [&] {
    const bool stalled = d.runtime.check_liveness(monotonic_ns());
    if (const std::uint64_t c = d.status().last.cycle; c != seen_cycle) {
      seen_cycle = c;
      seen_move_ns = monotonic_ns();
    }
    return stalled;
  };
  // A cycling thread is never stalled, whatever the scheduler does within 200 ms.
  const std::int64_t t0 = monotonic_ns();
  while (monotonic_ns() - t0 < 300'000'000) {
    EXPECT_FALSE(check());
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  ASSERT_GT(d.status().last.cycle, 50u);
  bus.hold_receive(true);  // the control thread blocks in its next read phase
  const std::int64_t held = monotonic_ns();
  bool stalled = false;
  while (!stalled && monotonic_ns() - held < 5'000'000'000) {
    stalled = check();
    if (!stalled) std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  const std::int64_t still_for = monotonic_ns() - seen_move_ns;
  ASSERT_TRUE(stalled);
  EXPECT_TRUE(d.runtime.stalled());
  // Not before loop.stall_ms without a cycle (less one 5 ms check round: the check before the one
  // that saw the last move may have seen it already). On a loaded machine the thread may stop
  // cycling before the hold, so the bound is from the last move seen, not from the hold.
  EXPECT_GE(still_for, 195'000'000) << "declared stalled after " << still_for << " ns without a cycle";
  const std::uint64_t stuck_at = seen_cycle;
  EXPECT_EQ(d.status().last.cycle, stuck_at);
  // What the checking thread sent while the control thread was stuck: the drive's disable frames.
  const auto sent = bus.sent();
  ASSERT_GE(sent.size(), 2u);
  EXPECT_TRUE(wire::is_mit_zero_command(sent[sent.size() - 2], 1, "AK80-6"));
  EXPECT_TRUE(wire::is_mit_special(sent.back(), 1, MitSpecial::kExitMotorMode));
  // Released, the control thread finds the stop request and runs its stop sequence.
  bus.hold_receive(false);
  d.runtime.stop();
  bus.serve_on_receive(false);
  d.rig.step(1'000'000);
  EXPECT_FALSE(d.rig.drive("can0", 1).enabled());
}

// --- set_setpoint ----------------------------------------------------------------------------

TEST(Runtime, SetSetpointRejectsUnknownJointsAndBadValuesAndStoresGoodOnes) {
  LockstepDaemon d(loop_table() + "[buses.can0]\ninterface = \"vcan0\"\n" + joint_table("shoulder", "can0", "mit", 1) +
                       joint_table("elbow", "can0", "mit", 2),
                   {sim_spec("mit", "vcan0", 1), sim_spec("mit", "vcan0", 2)});
  d.runtime.enable(kEnableTimeout);
  const servoloop::Setpoint before = d.setpoint(1);
  const double shoulder_hold = d.setpoint(0).position_rad;
  EXPECT_EQ(d.runtime.set_setpoint("knee", 0.1, 0, 0), "unknown joint 'knee' (joints: shoulder, elbow)");
  const double nan = std::nan(""), inf = std::numeric_limits<double>::infinity();
  EXPECT_EQ(d.runtime.set_setpoint("elbow", nan, 0, 0), "setpoint values must be finite numbers");
  EXPECT_EQ(d.runtime.set_setpoint("elbow", 0.1, inf, 0), "setpoint values must be finite numbers");
  EXPECT_EQ(d.runtime.set_setpoint("elbow", 0.1, 0, -inf), "setpoint values must be finite numbers");
  EXPECT_EQ(d.runtime.set_setpoint("elbow", 3.5, 0, 0),
            "position 3.5 rad is outside the limits of joint 'elbow' [-3, 3]");
  EXPECT_EQ(d.runtime.set_setpoint("elbow", -3.01, 0, 0).find("position -3.01 rad is outside"), 0u);
  EXPECT_EQ(d.runtime.set_setpoint("elbow", 0.1, 30.5, 0),
            "velocity 30.5 rad/s exceeds the velocity_limit of joint 'elbow' (30)");
  EXPECT_EQ(d.runtime.set_setpoint("elbow", 0.1, 0, -3.1),
            "torque_ff -3.1 N m exceeds the torque_limit of joint 'elbow' (3)");
  const servoloop::Setpoint unchanged = d.setpoint(1);
  EXPECT_EQ(unchanged.position_rad, before.position_rad) << "rejected setpoints are not stored";
  EXPECT_EQ(unchanged.velocity_rad_s, before.velocity_rad_s);
  EXPECT_EQ(unchanged.torque_ff_nm, before.torque_ff_nm);
  // At the limits is within them.
  EXPECT_EQ(d.runtime.set_setpoint("elbow", 3.0, -30.0, 3.0), "");
  const servoloop::Setpoint stored = d.setpoint(1);
  EXPECT_EQ(stored.position_rad, 3.0);
  EXPECT_EQ(stored.velocity_rad_s, -30.0);
  EXPECT_EQ(stored.acceleration_rad_s2, 0.0);
  EXPECT_EQ(stored.torque_ff_nm, 3.0);
  EXPECT_EQ(d.setpoint(0).position_rad, shoulder_hold) << "the other joint's setpoint is untouched";
  EXPECT_EQ(d.runtime.joint_index("elbow"), 1u);
  EXPECT_EQ(d.runtime.joint_index("knee"), std::nullopt);
}

// --- the bus factory -------------------------------------------------------------------------

TEST(Runtime, OpensEveryBusThroughTheFactoryOnceInFileOrder) {
  const std::string text = loop_table() + "[buses.left]\ninterface = \"vcan3\"\nfd = true\n[buses.right]\ninterface = \"vcan4\"\n" +
                           joint_table("a", "right", "mit", 1) + joint_table("b", "left", "mit", 2);
  std::vector<daemon::BusConfig> opened;
  std::vector<const can::Bus*> made;
  daemon::Runtime runtime(daemon::parse_config(text), [&](const daemon::BusConfig& b) -> std::unique_ptr<can::Bus> {
    opened.push_back(b);
    auto bus = std::make_unique<SimBus>(b.interface, b.fd);
    made.push_back(bus.get());
    return bus;
  });
  ASSERT_EQ(opened.size(), 2u);
  EXPECT_EQ(opened[0].name, "left");
  EXPECT_EQ(opened[0].interface, "vcan3");
  EXPECT_TRUE(opened[0].fd);
  EXPECT_EQ(opened[1].name, "right");
  EXPECT_EQ(opened[1].interface, "vcan4");
  EXPECT_FALSE(opened[1].fd);
  EXPECT_EQ(&runtime.bus(0), made[0]);
  EXPECT_EQ(&runtime.bus(1), made[1]);
  EXPECT_EQ(runtime.loop().joint_bus(0), 1u) << "joint a is on 'right'";
  EXPECT_EQ(runtime.loop().joint_bus(1), 0u);
}

TEST(Runtime, AFactoryThatReturnsNoBusIsACanErrorNamingTheBus) {
  const std::string text = loop_table() + "[buses.can0]\ninterface = \"vcan0\"\n" + joint_table("a", "can0", "mit", 1);
  try {
    daemon::Runtime runtime(daemon::parse_config(text), [](const daemon::BusConfig&) { return std::unique_ptr<can::Bus>(); });
    ADD_FAILURE() << "no exception";
  } catch (const CanError& e) {
    EXPECT_STREQ(e.what(), "bus 'can0': the bus factory returned no bus");
  }
}

TEST(Runtime, WithoutAFactoryItOpensSocketCan) {
  // No such interface on any host: the SocketCAN bus's own error names it.
  const std::string text =
      loop_table() + "[buses.can0]\ninterface = \"nosuchcan7\"\n" + joint_table("a", "can0", "mit", 1);
  try {
    daemon::Runtime runtime(daemon::parse_config(text));
    ADD_FAILURE() << "opened a SocketCAN interface that does not exist";
  } catch (const CanError& e) {
    EXPECT_NE(std::string(e.what()).find("nosuchcan7"), std::string::npos) << e.what();
  }
}

// --- the real-time path ----------------------------------------------------------------------

TEST(Runtime, CyclesOfTheAssembledDaemonAllocateNothing) {
  // Every protocol, an observer and a setpoint shaper: the objects the factories made.
  std::string text = mixed_config();
  text += "[joints.mit1.observer]\ntype = \"kalman\"\naccel_std = 300\n";
  text += "[joints.odrive3.observer]\ntype = \"alpha_beta\"\naccel_std = 300\n";
  text += "[joints.cia5.trajectory]\nmax_velocity = 2.0\nmax_acceleration = 10.0\nmax_jerk = 100.0\n";
  LockstepDaemon d(text, mixed_specs());
  d.runtime.enable(kEnableTimeout);
  ASSERT_EQ(d.runtime.set_setpoint("cia5", 0.5, 0.0, 0.0), "");
  d.tick(20);
  test::AllocationGuard guard;
  d.tick(500);
  EXPECT_EQ(guard.count(), 0u) << "ControlLoop::cycle on the Runtime's drives, controllers and estimators";
  EXPECT_EQ(d.status().fault.reason, rt::FaultReason::kNone);
}

}  // namespace
