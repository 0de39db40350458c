// SimulatedMitDrive driven with real protocol frames (built with the codec): motor mode, the
// impedance law, saturation, timeout, set-zero, and that a disabled drive applies no torque.
#include <gtest/gtest.h>

#include <array>
#include <cmath>

#include "alloc_counter.hpp"
#include "servoloop/core/error.hpp"
#include "servoloop/sim/simulated_mit_drive.hpp"

namespace mit = servoloop::drivers::mit;
using servoloop::ConfigError;
using servoloop::can::Frame;
using servoloop::sim::DcMotorParams;
using servoloop::sim::SimulatedMitDrive;
using servoloop::sim::SimulatedMitDriveParams;

namespace {

constexpr double kDt = 1e-4;

SimulatedMitDriveParams drive_params(std::uint32_t node = 2) {
  SimulatedMitDriveParams p;
  p.node_id = node;
  p.limits = *mit::model_limits("AK80-6");
  p.temperature_c = 31;
  return p;
}

DcMotorParams plant(double coulomb = 0.0, double limit = INFINITY) {
  DcMotorParams m;
  m.rotor_inertia = 1e-3;
  m.load_inertia = 1e-2;
  m.viscous = 0.05;
  m.coulomb = coulomb;
  m.torque_limit = limit;
  return m;
}

Frame special(std::uint32_t node, mit::MitSpecial s) {
  Frame f;
  f.id = node;
  f.len = 8;
  mit::encode_special(s, std::span<std::uint8_t, 8>(f.data.data(), 8));
  return f;
}

Frame command(std::uint32_t node, const mit::Command& c) {
  Frame f;
  f.id = node;
  f.len = 8;
  mit::encode_command(*mit::model_limits("AK80-6"), c, std::span<std::uint8_t, 8>(f.data.data(), 8));
  return f;
}

/// What the drive decodes from command(c): the values the impedance law really uses.
mit::Command as_received(const mit::Command& c) {
  const Frame f = command(1, c);
  return *mit::decode_command(*mit::model_limits("AK80-6"), f.payload());
}

mit::MitReply offer(SimulatedMitDrive& d, const Frame& f) {
  Frame reply;
  EXPECT_TRUE(d.handle(f, reply));
  EXPECT_EQ(reply.id, d.params().reply_can_id);
  const auto r = mit::decode_reply(d.params().limits, reply.payload());
  EXPECT_TRUE(r.has_value());
  return r.value_or(mit::MitReply{});
}

void run(SimulatedMitDrive& d, double seconds) {
  const auto steps = static_cast<int>(std::lround(seconds / kDt));
  for (int k = 0; k < steps; ++k) d.step(kDt);
}

}  // namespace

TEST(SimulatedMitDrive, DisabledDriveAppliesNoTorqueButStillReplies) {
  SimulatedMitDrive d{drive_params(), plant(), 0.5};
  const auto r = offer(d, command(2, {0.0, 0.0, 200.0, 2.0, 5.0}));
  EXPECT_EQ(r.motor_id, 2);
  EXPECT_NEAR(r.position_rad, 0.5, 25.0 / 65535);
  EXPECT_EQ(r.temperature_c, 31);
  run(d, 0.2);
  EXPECT_FALSE(d.enabled());
  EXPECT_EQ(d.torque_nm(), 0.0);
  EXPECT_EQ(d.velocity_rad_s(), 0.0);
  EXPECT_EQ(d.position_rad(), 0.5);
  EXPECT_EQ(d.counters().commands, 1u);
}

TEST(SimulatedMitDrive, MotorModeRunsTheImpedanceLawAtEverySubStep) {
  SimulatedMitDrive d{drive_params(), plant(), 0.2};
  offer(d, special(2, mit::MitSpecial::kEnterMotorMode));
  EXPECT_TRUE(d.enabled());
  const mit::Command sent{0.4, 0.5, 20.0, 0.8, 0.3};  // ~4.7 N m: below saturation
  offer(d, command(2, sent));
  const auto c = as_received(sent);
  for (int k = 0; k < 50; ++k) {
    const double p = d.position_rad();
    const double v = d.velocity_rad_s();
    d.step(kDt);
    const double expected = c.kp_nm_per_rad * (c.position_rad - p) + c.kd_nm_s_per_rad * (c.velocity_rad_s - v) + c.torque_nm;
    ASSERT_NEAR(d.torque_nm(), expected, 1e-12) << k;
  }
  // Without friction the PD settles at rest where kp (p_des - p) + kd v_des + t_ff = 0; the
  // decoded v_des and t_ff are half an LSB off zero, which shifts the rest point measurably.
  const mit::Command hold{1.0, 0.0, 20.0, 0.8, 0.0};
  const auto h = as_received(hold);
  for (int k = 0; k < 20; ++k) {  // re-sent every 50 ms, inside the 100 ms timeout
    offer(d, command(2, hold));
    run(d, 0.05);
  }
  const double rest = h.position_rad + (h.kd_nm_s_per_rad * h.velocity_rad_s + h.torque_nm) / h.kp_nm_per_rad;
  EXPECT_NEAR(d.position_rad(), rest, 1e-5);
  EXPECT_NE(rest, 1.0);
  EXPECT_NEAR(d.velocity_rad_s(), 0.0, 1e-4);
}

TEST(SimulatedMitDrive, TorqueSaturatesAtTheModelLimitAndThePlantLimit) {
  SimulatedMitDrive model_limited{drive_params(), plant(), 0.0};
  offer(model_limited, special(2, mit::MitSpecial::kEnterMotorMode));
  offer(model_limited, command(2, {10.0, 0.0, 500.0, 0.0, 0.0}));  // 5000 N m asked
  model_limited.step(kDt);
  EXPECT_DOUBLE_EQ(model_limited.torque_nm(), 12.0);  // AK80-6 t_max

  SimulatedMitDrive plant_limited{drive_params(), plant(0.0, 3.0), 0.0};
  offer(plant_limited, special(2, mit::MitSpecial::kEnterMotorMode));
  offer(plant_limited, command(2, {-10.0, 0.0, 500.0, 0.0, 0.0}));
  plant_limited.step(kDt);
  EXPECT_DOUBLE_EQ(plant_limited.torque_nm(), -3.0);
}

TEST(SimulatedMitDrive, TimeoutCutsTorqueUntilTheNextCommand) {
  auto params = drive_params();
  params.timeout_ns = 100'000'000;
  SimulatedMitDrive d{params, plant(), 0.0};
  offer(d, special(2, mit::MitSpecial::kEnterMotorMode));
  offer(d, command(2, {0, 0, 0, 0, 1.0}));
  run(d, 0.099);
  EXPECT_FALSE(d.timed_out());
  EXPECT_NEAR(d.torque_nm(), 1.0, 24.0 / 4095);
  run(d, 0.002);
  EXPECT_TRUE(d.timed_out());
  EXPECT_EQ(d.torque_nm(), 0.0);
  EXPECT_EQ(d.counters().timeouts, 1u);
  EXPECT_TRUE(d.enabled());  // still in motor mode: only the command is dropped
  run(d, 1.0);
  EXPECT_EQ(d.counters().timeouts, 1u);  // one cut per silence, not one per sub-step
  offer(d, command(2, {0, 0, 0, 0, -1.0}));
  d.step(kDt);
  EXPECT_FALSE(d.timed_out());
  EXPECT_NEAR(d.torque_nm(), -1.0, 24.0 / 4095);

  params.timeout_ns = 0;  // disabled: the last command holds forever
  SimulatedMitDrive forever{params, plant(), 0.0};
  offer(forever, special(2, mit::MitSpecial::kEnterMotorMode));
  offer(forever, command(2, {0, 0, 0, 0, 1.0}));
  run(forever, 1.0);
  EXPECT_NEAR(forever.torque_nm(), 1.0, 24.0 / 4095);
  EXPECT_EQ(forever.counters().timeouts, 0u);
}

TEST(SimulatedMitDrive, ExitAndReenterStartFromZeroTorque) {
  SimulatedMitDrive d{drive_params(), plant(), 0.0};
  offer(d, special(2, mit::MitSpecial::kEnterMotorMode));
  offer(d, command(2, {0, 0, 0, 0, 2.0}));
  run(d, 0.01);
  EXPECT_GT(d.torque_nm(), 1.9);
  offer(d, special(2, mit::MitSpecial::kExitMotorMode));
  d.step(kDt);
  EXPECT_FALSE(d.enabled());
  EXPECT_EQ(d.torque_nm(), 0.0);
  offer(d, special(2, mit::MitSpecial::kEnterMotorMode));
  d.step(kDt);
  EXPECT_EQ(d.torque_nm(), 0.0);  // no kick from the command before the exit
  EXPECT_EQ(d.counters().enters, 2u);
  EXPECT_EQ(d.counters().exits, 1u);
}

TEST(SimulatedMitDrive, SetZeroShiftsTheReportedPositionAndRepliesPrecedeTheAction) {
  SimulatedMitDrive d{drive_params(), plant(), 2.0};
  const auto before = offer(d, special(2, mit::MitSpecial::kSetZero));
  EXPECT_NEAR(before.position_rad, 2.0, 25.0 / 65535);  // state at receipt, as the firmware does
  EXPECT_EQ(d.position_rad(), 0.0);
  EXPECT_EQ(d.plant().state().position_rad, 2.0);
  const auto after = offer(d, special(2, mit::MitSpecial::kEnterMotorMode));
  EXPECT_NEAR(after.position_rad, 0.0, 25.0 / 65535);
  EXPECT_EQ(d.counters().zeros, 1u);
}

TEST(SimulatedMitDrive, RepliesUseTheConfiguredIdAndFormat) {
  auto params = drive_params(7);
  params.reply_can_id = 0x100;
  params.reply_format = mit::MitReplyFormat::kShort6;
  SimulatedMitDrive d{params, plant(), 0.0};
  Frame reply;
  ASSERT_TRUE(d.handle(special(7, mit::MitSpecial::kEnterMotorMode), reply));
  EXPECT_EQ(reply.id, 0x100u);
  EXPECT_EQ(reply.len, 6);
  EXPECT_EQ(reply.data[0], 7);
}

TEST(SimulatedMitDrive, IgnoresOtherIdsAndCountsMalformedFrames) {
  SimulatedMitDrive d{drive_params(2), plant(), 0.0};
  Frame reply;
  EXPECT_FALSE(d.handle(special(3, mit::MitSpecial::kEnterMotorMode), reply));
  Frame ext = special(2, mit::MitSpecial::kEnterMotorMode);
  ext.extended = true;
  EXPECT_FALSE(d.handle(ext, reply));
  EXPECT_EQ(d.counters().rx_frames, 0u);
  Frame short_frame = special(2, mit::MitSpecial::kEnterMotorMode);
  short_frame.len = 7;
  EXPECT_FALSE(d.handle(short_frame, reply));
  Frame rtr = special(2, mit::MitSpecial::kEnterMotorMode);
  rtr.rtr = true;
  EXPECT_FALSE(d.handle(rtr, reply));
  EXPECT_EQ(d.counters().malformed, 2u);
  EXPECT_EQ(d.counters().tx_frames, 0u);
  EXPECT_FALSE(d.enabled());
}

TEST(SimulatedMitDrive, RejectsBadParameters) {
  auto p = drive_params(0);
  EXPECT_THROW((SimulatedMitDrive{p, plant()}), ConfigError);
  p = drive_params();
  p.reply_format = mit::MitReplyFormat::kAuto;
  EXPECT_THROW((SimulatedMitDrive{p, plant()}), ConfigError);
  p = drive_params();
  p.timeout_ns = -1;
  EXPECT_THROW((SimulatedMitDrive{p, plant()}), ConfigError);
  p = drive_params();
  p.reply_can_id = 0x800;
  EXPECT_THROW((SimulatedMitDrive{p, plant()}), ConfigError);
}

TEST(SimulatedMitDrive, HandleAndStepDoNotAllocate) {
  SimulatedMitDrive d{drive_params(), plant(0.05), 0.0};
  const Frame enter = special(2, mit::MitSpecial::kEnterMotorMode);
  const Frame cmd = command(2, {0.5, 0, 10, 0.5, 0});
  Frame reply;
  servoloop::test::AllocationGuard guard;
  d.handle(enter, reply);
  for (int k = 0; k < 1000; ++k) {
    d.handle(cmd, reply);
    for (int s = 0; s < 10; ++s) d.step(kDt);
  }
  EXPECT_EQ(guard.count(), 0u);
}
