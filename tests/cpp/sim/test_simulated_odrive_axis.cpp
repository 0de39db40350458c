// OdriveDrive (host) against SimulatedOdriveAxis (drive) in lockstep over a VirtualBus: enabling to
// closed loop, torque / velocity / position control moving the plant, the watchdog, estop and
// clear errors, RTR requests, cyclic rates, malformed frames counted, allocation-freedom; and the
// servoloop-sim factory's key checking.
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <numbers>
#include <optional>
#include <string>

#include "alloc_counter.hpp"
#include "servoloop/can/virtual_bus.hpp"
#include "servoloop/core/error.hpp"
#include "servoloop/drivers/odrive_drive.hpp"
#include "servoloop/sim/odrive_spec.hpp"
#include "servoloop/sim/sim_config.hpp"
#include "servoloop/sim/simulated_odrive_axis.hpp"

namespace od = servoloop::drivers::odrive;
using servoloop::ConfigError;
using servoloop::can::Frame;
using servoloop::can::VirtualBus;
using servoloop::can::VirtualBusHub;
using servoloop::JointCommand;
using servoloop::drivers::OdriveCommandMode;
using servoloop::drivers::OdriveDrive;
using servoloop::drivers::OdriveDriveParams;
using servoloop::sim::DcMotorParams;
using servoloop::sim::SimulatedOdriveAxis;
using servoloop::sim::SimulatedOdriveParams;

namespace {

constexpr double kGear = 2.0;
constexpr std::int64_t kSubstepNs = 100'000;  // 0.1 ms, the simulator's default
constexpr std::int64_t kCycleNs = 1'000'000;  // 1 ms control period

DcMotorParams plant() {
  DcMotorParams m;
  m.rotor_inertia = 1e-4;
  m.gear_ratio = kGear;
  m.load_inertia = 1e-3;  // joint inertia 1.4e-3 kg m^2
  return m;
}

SimulatedOdriveParams axis_params() {
  SimulatedOdriveParams p;
  p.node_id = 3;
  p.encoder_period_ns = 1'000'000;  // one estimate per control period
  p.current_limit_a = 50.0F;        // 2 N m at the motor
  p.vel_limit_turns_s = 20.0F;
  return p;
}

/// Host and axis on one hub, advanced together: the host sends, then the axis serves and
/// integrates one control period in sub-steps, then the host reads.
struct Rig {
  explicit Rig(OdriveCommandMode mode, SimulatedOdriveParams p = axis_params(), const DcMotorParams& m = plant())
      : drive(OdriveDriveParams{p.node_id, m.gear_ratio, mode}), axis(p, m) {}

  void send(std::span<const Frame> frames) { ASSERT_EQ(host.send_batch(frames), frames.size()); }
  void enable() {
    std::array<Frame, 3> f{};
    send(std::span<const Frame>(f.data(), drive.encode_enable(f)));
  }
  void command(const JointCommand& c) {
    std::array<Frame, 1> f{};
    send(std::span<const Frame>(f.data(), drive.encode_command(c, f)));
  }

  void cycle() noexcept {
    std::size_t n = sim.receive(rx);
    for (std::size_t i = 0; i < n; ++i) {
      const auto r = axis.handle(rx[i], now_ns, out);
      for (std::size_t k = 0; k < r.replies; ++k) (void)sim.send(out[k]);
    }
    for (std::int64_t t = 0; t < kCycleNs; t += kSubstepNs) {
      now_ns += kSubstepNs;
      hub.set_time_ns(now_ns);
      const std::size_t m = axis.step(static_cast<double>(kSubstepNs) * 1e-9, now_ns, out);
      for (std::size_t k = 0; k < m; ++k) (void)sim.send(out[k]);
    }
    n = host.receive(rx);
    for (std::size_t i = 0; i < n; ++i) (void)drive.handle(rx[i]);
  }

  /// Run ms control periods, sending cmd each period when given.
  void run_ms(int ms, std::optional<JointCommand> cmd = std::nullopt) {
    for (int i = 0; i < ms; ++i) {
      if (cmd) command(*cmd);
      cycle();
    }
  }

  VirtualBusHub hub{};
  VirtualBus host{hub};
  VirtualBus sim{hub};
  OdriveDrive drive;
  SimulatedOdriveAxis axis;
  std::int64_t now_ns = 0;
  std::array<Frame, 64> rx{};
  std::array<Frame, 8> out{};
};

JointCommand torque(double nm) {
  JointCommand c;
  c.torque_nm = nm;
  return c;
}

}  // namespace

TEST(SimulatedOdriveAxis, EnableReachesClosedLoopAndTheHeartbeatSaysSo) {
  Rig rig(OdriveCommandMode::kTorque);
  rig.run_ms(5);
  EXPECT_FALSE(rig.axis.enabled());
  EXPECT_EQ(rig.drive.last_heartbeat().axis_state, static_cast<std::uint8_t>(od::AxisState::kIdle));
  rig.enable();
  rig.run_ms(150, torque(0.0));
  EXPECT_TRUE(rig.axis.enabled());
  EXPECT_EQ(rig.axis.control_mode(), od::ControlMode::kTorque);
  EXPECT_EQ(rig.drive.last_heartbeat().axis_state, static_cast<std::uint8_t>(od::AxisState::kClosedLoopControl));
  EXPECT_EQ(rig.drive.state().error_code, 0);
  EXPECT_EQ(rig.axis.counters().malformed, 0u);
  EXPECT_EQ(rig.drive.counters().malformed, 0u);
}

TEST(SimulatedOdriveAxis, CyclicMessagesComeAtTheirRates) {
  Rig rig(OdriveCommandMode::kTorque);
  rig.run_ms(1000);
  // Heartbeat every 100 ms and estimates every 1 ms, the first at the first sub-step (0.1 ms)
  // and the last at t = 1000 ms.
  EXPECT_EQ(rig.drive.counters().heartbeats, 1u + 10u);
  EXPECT_EQ(rig.drive.feedback_count(), 1u + 1000u);
  auto p = axis_params();
  p.encoder_period_ns = 10'000'000;
  p.torques_period_ns = 20'000'000;
  Rig slow(OdriveCommandMode::kTorque, p);
  slow.run_ms(1000);
  EXPECT_EQ(slow.drive.feedback_count(), 1u + 100u);
  EXPECT_EQ(slow.drive.counters().status, 1u + 50u);  // torques
}

TEST(SimulatedOdriveAxis, TorqueModeAcceleratesTheJointThroughTheGear) {
  Rig rig(OdriveCommandMode::kTorque);
  rig.enable();
  rig.run_ms(1, torque(0.0));
  const double t0 = static_cast<double>(rig.now_ns) * 1e-9;
  const double v0 = rig.axis.velocity_rad_s();
  rig.run_ms(40, torque(0.7));  // 0.35 N m at the motor, inside the 2 N m limit
  const double t = static_cast<double>(rig.now_ns) * 1e-9 - t0;
  const double j = plant().joint_inertia();
  EXPECT_NEAR(rig.axis.velocity_rad_s() - v0, 0.7 / j * t, 0.7 / j * 2e-3);  // within one period
  EXPECT_NEAR(rig.axis.torque_nm(), 0.7, 1e-6);
  // The host sees the same motion in joint units (f32 turns, at most one period old).
  EXPECT_NEAR(rig.drive.state().velocity_rad_s, rig.axis.velocity_rad_s(), 0.7 / j * 1.1e-3);
  EXPECT_NEAR(rig.drive.state().position_rad, rig.axis.position_rad(), 0.7 / j * t * 1.1e-3 + 1e-5);

  // Held on, the torque-mode velocity limit (vel_limit, 20 turn/s at the motor) takes over.
  rig.run_ms(500, torque(0.7));
  const double limit_rad_s = 20.0 * 2.0 * std::numbers::pi / kGear;
  EXPECT_NEAR(rig.axis.velocity_rad_s(), limit_rad_s, 0.01 * limit_rad_s);
  EXPECT_LT(rig.axis.velocity_rad_s(), limit_rad_s);
}

TEST(SimulatedOdriveAxis, TorqueModeIsCappedByTheCurrentLimit) {
  Rig rig(OdriveCommandMode::kTorque);
  rig.enable();
  rig.run_ms(3, torque(100.0));  // short enough that the velocity limit does not bite yet
  EXPECT_NEAR(rig.axis.torque_nm(), 50.0 * 0.04 * kGear, 1e-5);  // current_limit * kt * gear
}

TEST(SimulatedOdriveAxis, VelocityModeHoldsTheCommandedVelocity) {
  Rig rig(OdriveCommandMode::kVelocity);
  rig.enable();
  JointCommand c;
  c.velocity_rad_s = 3.0;
  rig.run_ms(1000, c);
  EXPECT_NEAR(rig.axis.velocity_rad_s(), 3.0, 0.03);
  EXPECT_NEAR(rig.drive.state().velocity_rad_s, 3.0, 0.03);
}

TEST(SimulatedOdriveAxis, PositionModeConvergesAndTheGainsChangeOverCan) {
  Rig rig(OdriveCommandMode::kPosition);
  rig.enable();
  JointCommand c;
  c.position_rad = 1.0;
  rig.run_ms(1500, c);
  EXPECT_NEAR(rig.drive.state().position_rad, 1.0, 1e-3);
  EXPECT_NEAR(rig.drive.state().velocity_rad_s, 0.0, 1e-2);

  // With the position gain zeroed over CAN the axis no longer follows a new target.
  Frame f;
  od::encode(3, od::SetPosGain{0.0F}, f);
  rig.send(std::span<const Frame>(&f, 1));
  od::encode(3, od::SetVelGains{0.3F, 0.0F}, f);
  rig.send(std::span<const Frame>(&f, 1));
  c.position_rad = 2.0;
  rig.run_ms(500, c);
  EXPECT_EQ(rig.axis.live_params().pos_gain, 0.0F);
  EXPECT_EQ(rig.axis.live_params().vel_gain, 0.3F);
  EXPECT_NEAR(rig.drive.state().position_rad, 1.0, 0.05);
}

TEST(SimulatedOdriveAxis, WatchdogDisarmsWhenCommandsStopAndClearErrorsRecovers) {
  SimulatedOdriveParams p = axis_params();
  p.watchdog_timeout_ns = 100'000'000;  // as if configured in the firmware before start
  Rig rig(OdriveCommandMode::kTorque, p);
  rig.enable();
  rig.run_ms(200, torque(0.05));
  ASSERT_TRUE(rig.axis.enabled());
  rig.run_ms(98);  // within the 100 ms timeout
  EXPECT_TRUE(rig.axis.enabled());
  rig.run_ms(250);
  EXPECT_FALSE(rig.axis.enabled());
  EXPECT_TRUE(rig.axis.timed_out());
  EXPECT_EQ(rig.axis.counters().watchdog_trips, 1u);
  EXPECT_EQ(rig.axis.torque_nm(), 0.0);
  const std::uint32_t watchdog = od::bit(od::ErrorBit::kWatchdogTimerExpired);
  EXPECT_EQ(rig.drive.last_heartbeat().axis_error & watchdog, watchdog);
  EXPECT_EQ(rig.drive.last_heartbeat().axis_state, static_cast<std::uint8_t>(od::AxisState::kIdle));
  EXPECT_EQ(rig.drive.state().error_code, OdriveDrive::error_code_of(watchdog));

  rig.enable();  // clear errors, mode, closed loop
  rig.run_ms(150, torque(0.0));
  EXPECT_TRUE(rig.axis.enabled());
  EXPECT_FALSE(rig.axis.timed_out());
  EXPECT_EQ(rig.drive.state().error_code, 0);
}

TEST(SimulatedOdriveAxis, EstopDisarmsAndArmingIsRefusedUntilErrorsAreCleared) {
  Rig rig(OdriveCommandMode::kTorque);
  rig.enable();
  rig.run_ms(10, torque(0.1));
  std::array<Frame, 1> f{};
  rig.send(std::span<const Frame>(f.data(), rig.drive.encode_estop(f)));
  rig.run_ms(1, torque(0.1));
  EXPECT_FALSE(rig.axis.enabled());
  EXPECT_EQ(rig.axis.disarm_reason(), od::bit(od::ErrorBit::kEstopRequested));

  Frame arm;
  od::encode(3, od::SetAxisState{8}, arm);
  rig.send(std::span<const Frame>(&arm, 1));
  rig.run_ms(120, torque(0.1));
  EXPECT_FALSE(rig.axis.enabled());
  EXPECT_EQ(rig.axis.counters().refused_arms, 1u);
  EXPECT_EQ(rig.drive.last_heartbeat().procedure_result, static_cast<std::uint8_t>(od::ProcedureResult::kDisarmed));
  EXPECT_NE(rig.drive.state().error_code, 0);

  // The host can ask what happened.
  rig.send(std::span<const Frame>(f.data(), rig.drive.encode_request(od::Cmd::kGetError, f)));
  rig.run_ms(1);
  EXPECT_EQ(rig.drive.last_error_status().disarm_reason, od::bit(od::ErrorBit::kEstopRequested));

  rig.enable();
  rig.run_ms(120, torque(0.1));
  EXPECT_TRUE(rig.axis.enabled());
  EXPECT_EQ(rig.axis.active_errors(), 0u);
  EXPECT_EQ(rig.drive.state().error_code, 0);
}

TEST(SimulatedOdriveAxis, RemoteRequestsAreAnsweredWithTheStateAtReceipt) {
  auto p = axis_params();
  p.encoder_period_ns = 0;
  p.heartbeat_period_ns = 0;
  Rig rig(OdriveCommandMode::kTorque, p);
  rig.enable();
  rig.run_ms(100, torque(0.4));
  EXPECT_EQ(rig.drive.feedback_count(), 0u);  // nothing cyclic
  std::array<Frame, 1> f{};
  for (const auto cmd : {od::Cmd::kGetEncoderEstimates, od::Cmd::kGetTorques, od::Cmd::kHeartbeat}) {
    rig.send(std::span<const Frame>(f.data(), rig.drive.encode_request(cmd, f)));
  }
  rig.run_ms(1, torque(0.4));
  EXPECT_EQ(rig.drive.feedback_count(), 1u);
  EXPECT_EQ(rig.drive.counters().heartbeats, 1u);
  EXPECT_NEAR(rig.drive.state().torque_nm, 0.4, 1e-6);
  EXPECT_EQ(rig.axis.counters().requests, 3u);
  // An RTR the axis cannot answer (Address) is counted, not answered.
  rig.send(std::span<const Frame>(f.data(), rig.drive.encode_request(od::Cmd::kAddress, f)));
  rig.run_ms(1, torque(0.4));
  EXPECT_EQ(rig.axis.counters().requests, 3u);
  EXPECT_EQ(rig.axis.counters().unsupported, 1u);
}

TEST(SimulatedOdriveAxis, MalformedFramesAreCountedOnBothSidesAndChangeNothing) {
  Rig rig(OdriveCommandMode::kTorque);
  rig.enable();
  rig.run_ms(10, torque(0.0));
  const std::array<std::uint8_t, 8> junk{1, 2, 3, 4, 5, 6, 7, 8};
  Frame short_torque = Frame::classic(od::can_id(3, od::Cmd::kSetInputTorque), std::span(junk.data(), 3));
  Frame unknown = Frame::classic(3U << 5 | 0x10U, junk);
  Frame rtr_set = Frame::classic(od::can_id(3, od::Cmd::kSetLimits), {});
  rtr_set.rtr = true;
  Frame other_node = Frame::classic(od::can_id(4, od::Cmd::kSetInputTorque), junk);
  for (const Frame& f : {short_torque, unknown, rtr_set, other_node}) rig.send(std::span<const Frame>(&f, 1));
  rig.run_ms(1);
  EXPECT_EQ(rig.axis.counters().malformed, 3u);
  EXPECT_TRUE(rig.axis.enabled());
  EXPECT_EQ(rig.axis.torque_nm(), 0.0);

  // A truncated heartbeat and an undefined command from "the drive" reach the host.
  Frame bad_hb = Frame::classic(od::can_id(3, od::Cmd::kHeartbeat), std::span(junk.data(), 4));
  ASSERT_EQ(rig.sim.send(bad_hb), servoloop::can::SendStatus::kOk);
  ASSERT_EQ(rig.sim.send(Frame::classic(3U << 5 | 0x1EU, junk)), servoloop::can::SendStatus::kOk);
  const auto before = rig.drive.counters().heartbeats;
  rig.run_ms(1);
  EXPECT_EQ(rig.drive.counters().malformed, 2u);
  EXPECT_EQ(rig.drive.counters().heartbeats, before);
}

TEST(SimulatedOdriveAxis, StepAndHandleDoNotAllocate) {
  Rig rig(OdriveCommandMode::kPosition);
  rig.enable();
  rig.run_ms(5);
  JointCommand c;
  c.position_rad = 0.5;
  std::array<Frame, 1> f{};
  servoloop::test::AllocationGuard g;
  for (int i = 0; i < 200; ++i) {
    (void)rig.host.send(f[0] = [&] {
      rig.drive.encode_command(c, f);
      return f[0];
    }());
    rig.cycle();
  }
  EXPECT_EQ(g.count(), 0u);
  EXPECT_GT(rig.axis.counters().inputs, 199u);
}

TEST(SimulatedOdriveAxis, FactoryReadsItsKeysAndRejectsBadOnes) {
  servoloop::sim::MotorSpec spec;
  spec.text = "protocol=odrive,id=3,encoder_ms=1";
  spec.protocol = "odrive";
  spec.node_id = 3;
  spec.motor = plant();
  spec.options = {{"encoder_ms", "1"}, {"watchdog_ms", "50"}, {"vel_limit", "8"}};
  const auto drive = servoloop::sim::make_simulated_odrive(spec);
  ASSERT_NE(drive, nullptr);
  EXPECT_EQ(drive->protocol(), "odrive");
  EXPECT_EQ(drive->node_id(), 3u);
  const auto& axis = dynamic_cast<const SimulatedOdriveAxis&>(*drive);
  EXPECT_EQ(axis.params().encoder_period_ns, 1'000'000);
  EXPECT_EQ(axis.params().watchdog_timeout_ns, 50'000'000);
  EXPECT_EQ(axis.params().vel_limit_turns_s, 8.0F);
  EXPECT_EQ(axis.params().heartbeat_period_ns, 100'000'000);

  auto expect_error = [](servoloop::sim::MotorSpec s, const char* needle) {
    try {
      (void)servoloop::sim::make_simulated_odrive(s);
      ADD_FAILURE() << "accepted " << s.text;
    } catch (const ConfigError& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
  };
  auto bad = spec;
  bad.options = {{"encoder_ms", "-1"}};
  expect_error(bad, "encoder_ms");
  bad.options = {{"reply_len", "8"}};  // an MIT key
  expect_error(bad, "heartbeat_ms");   // the message lists what is accepted
  bad = spec;
  bad.node_id = 63;
  expect_error(bad, "0..62");
  bad = spec;
  bad.model = "AK80-6";
  expect_error(bad, "model");
}

// ---- the firmware's cascade at its defaults (issue 15 item 5) --------------------------------------

namespace {

constexpr double kTwoPi = 2.0 * std::numbers::pi;

/// The firmware's defaults; only the node id and the estimate rate (what the host sees) are ours.
SimulatedOdriveParams firmware_defaults() {
  SimulatedOdriveParams p;
  p.node_id = 3;
  p.encoder_period_ns = 1'000'000;
  return p;
}

/// The plant servoloop-sim gives a protocol=odrive motor by default (gear 1: turns are the joint's).
DcMotorParams default_odrive_plant() { return servoloop::sim::parse_motor_spec("protocol=odrive,id=3").motor; }

/// Velocity mode at vel_turns_s for settle_ms, then the mean velocity estimate [turn/s] over 500 ms more.
double steady_velocity_turns_s(Rig& rig, double vel_turns_s, int settle_ms) {
  JointCommand c;
  c.velocity_rad_s = vel_turns_s * kTwoPi / rig.axis.plant().params().gear_ratio;
  rig.run_ms(settle_ms, c);
  double sum = 0.0;
  for (int i = 0; i < 500; ++i) {
    rig.run_ms(1, c);
    sum += rig.axis.velocity_turns_s();
  }
  return sum / 500.0;
}

}  // namespace

TEST(SimulatedOdriveCascade, DefaultAxisReachesItsVelocityCommandAndIsHeldAtVelLimit) {
  Rig rig(OdriveCommandMode::kVelocity, firmware_defaults(), default_odrive_plant());
  rig.enable();
  EXPECT_NEAR(steady_velocity_turns_s(rig, 1.5, 2000), 1.5, 0.01 * 1.5);
  // vel_limit (2 turn/s) clamps a 3 turn/s command; below vel_limit_tolerance * vel_limit, no error.
  EXPECT_NEAR(steady_velocity_turns_s(rig, 3.0, 2000), 2.0, 0.01 * 2.0);
  EXPECT_TRUE(rig.axis.enabled());
  EXPECT_EQ(rig.axis.active_errors(), 0u);
}

TEST(SimulatedOdriveCascade, OverspeedBeyondTheToleranceDisarmsWithVelocityLimitViolation) {
  Rig rig(OdriveCommandMode::kVelocity, firmware_defaults(), default_odrive_plant());
  rig.enable();
  EXPECT_NEAR(steady_velocity_turns_s(rig, 1.5, 2000), 1.5, 0.015);
  // Lowering vel_limit to 1 turn/s leaves the axis at 1.5 > 1.2 * 1 turn/s: the firmware's
  // overspeed check (enable_overspeed_error) disarms it.
  Frame f;
  od::encode(3, od::SetLimits{1.0F, 10.0F}, f);
  rig.send(std::span<const Frame>(&f, 1));
  rig.run_ms(2);
  EXPECT_FALSE(rig.axis.enabled());
  const std::uint32_t violation = od::bit(od::ErrorBit::kVelocityLimitViolation);
  EXPECT_EQ(rig.axis.active_errors(), violation);
  EXPECT_EQ(rig.axis.disarm_reason(), violation);
  rig.run_ms(100);
  EXPECT_EQ(rig.drive.last_heartbeat().axis_error & violation, violation);
}

TEST(SimulatedOdriveCascade, DefaultAxisReachesAPositionTarget) {
  Rig rig(OdriveCommandMode::kPosition, firmware_defaults(), default_odrive_plant());
  rig.enable();
  JointCommand c;
  c.position_rad = 3.0 * kTwoPi;  // 3 turns: the move runs at vel_limit
  double peak_turns_s = 0.0;
  for (int i = 0; i < 3000; ++i) {
    rig.run_ms(1, c);
    peak_turns_s = std::max(peak_turns_s, std::abs(rig.axis.velocity_turns_s()));
  }
  EXPECT_NEAR(rig.axis.position_turns(), 3.0, 1e-3);
  EXPECT_NEAR(rig.axis.velocity_turns_s(), 0.0, 1e-2);
  EXPECT_NEAR(peak_turns_s, 2.0, 0.05);  // vel_limit, well inside the overspeed tolerance
  EXPECT_TRUE(rig.axis.enabled());
}

TEST(SimulatedOdriveCascade, IntegratorDoesNotWindUpAtTheCurrentLimit) {
  // A viscous load that needs more than the default 0.4 N m (10 A * 0.04 N m/A) above
  // (0.4 - 0.05) / 0.05 = 7 rad/s: a 1.5 turn/s command saturates the current (so the joint plant
  // that servoloop-sim gave an ODrive before topped out at 1.1 turn/s).
  DcMotorParams heavy = default_odrive_plant();
  heavy.viscous = 0.05;
  heavy.coulomb = 0.05;
  Rig rig(OdriveCommandMode::kVelocity, firmware_defaults(), heavy);
  rig.enable();
  const double top = steady_velocity_turns_s(rig, 1.5, 3000);
  EXPECT_NEAR(top, 7.0 / kTwoPi, 0.01 * 7.0 / kTwoPi);
  EXPECT_NEAR(rig.axis.torque_setpoint_nm(), 0.4, 0.01);
  // Saturated for 3.5 s, the integrator decays whenever it would push past the limit: it stays
  // just below the limit minus the proportional term (it would have grown by 0.45 N m without).
  const double proportional_nm = (1.5 - top) / 6.0;
  EXPECT_LE(rig.axis.vel_integrator_torque_nm(), 0.4 - proportional_nm + 1e-3);
  EXPECT_GE(rig.axis.vel_integrator_torque_nm(), 0.4 - proportional_nm - 0.01);
  // A reachable command then settles at the PI's own pace (ki / (kv + load) ~ 1.4 s here).
  EXPECT_NEAR(steady_velocity_turns_s(rig, 0.5, 6000), 0.5, 0.01 * 0.5);
}
