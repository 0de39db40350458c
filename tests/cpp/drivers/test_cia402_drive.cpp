// Cia402Drive on its own (frames built by hand and from canopen's golden PDOs): routing, the
// enable/command/disable controlwords driven by the statusword it last saw, targets per mode in
// drive units, EMCY and fault in error_code, heartbeat timeout, allocation-freedom. And the
// SdoClient against a scripted server on a VirtualBus (timeouts, retries, aborts).
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <numbers>
#include <string>

#include "alloc_counter.hpp"
#include "servoloop/can/virtual_bus.hpp"
#include "servoloop/core/error.hpp"
#include "servoloop/drivers/canopen_sdo_client.hpp"
#include "servoloop/drivers/cia402_drive.hpp"
#include "test_cia402_golden.hpp"

namespace co = servoloop::drivers::canopen;
namespace c402 = servoloop::drivers::cia402;
using servoloop::ConfigError;
using servoloop::ProtocolError;
using servoloop::TimeoutError;
using servoloop::can::Frame;
using servoloop::can::VirtualBus;
using servoloop::can::VirtualBusHub;
using servoloop::drivers::Cia402Drive;
using servoloop::drivers::Cia402DriveParams;
using servoloop::drivers::FrameResult;
using servoloop::JointCommand;
using servoloop::test::cia402_golden;
using servoloop::test::golden_frame;
using State = c402::State;

namespace {

Cia402DriveParams params(c402::Mode mode = c402::Mode::kCyclicSyncPosition, std::uint8_t node = 5) {
  Cia402DriveParams p;
  p.node_id = node;
  p.mode = mode;
  p.scaling.increments_per_rev = 65536;
  p.scaling.gear_ratio = 1;
  p.scaling.rated_torque_nm = 1.0;
  return p;
}

Frame tpdo1(std::uint16_t statusword, std::int32_t position, std::uint8_t node = 5) {
  std::array<std::uint8_t, 6> b{};
  b[0] = static_cast<std::uint8_t>(statusword);
  b[1] = static_cast<std::uint8_t>(statusword >> 8);
  const auto p = static_cast<std::uint32_t>(position);
  for (int i = 0; i < 4; ++i) b[2 + i] = static_cast<std::uint8_t>(p >> (8 * i));
  Frame f = Frame::classic(co::tpdo_cob_id(1, node), b);
  f.timestamp_ns = 42;
  return f;
}

/// The controlword and target of an RPDO1 (controlword 16 bit + a 32- or 16-bit target).
std::pair<std::uint16_t, std::int32_t> rpdo1(const Frame& f) {
  EXPECT_EQ(f.id, co::rpdo_cob_id(1, 5));
  const auto cw = static_cast<std::uint16_t>(f.data[0] | f.data[1] << 8);
  std::uint32_t t = 0;
  for (std::size_t i = 2; i < f.len; ++i) t |= std::uint32_t{f.data[i]} << (8 * (i - 2));
  return {cw, f.len == 6 ? static_cast<std::int32_t>(t) : static_cast<std::int16_t>(t)};
}

}  // namespace

TEST(Cia402Drive, RejectsBadParametersNamingThem) {
  auto p = params();
  p.node_id = 0;
  EXPECT_THROW(Cia402Drive{p}, ConfigError);
  p = params();
  p.scaling.gear_ratio = -1;
  EXPECT_THROW(Cia402Drive{p}, ConfigError);
  p = params();
  p.rpdos = servoloop::drivers::default_rpdos(c402::Mode::kCyclicSyncTorque);  // no 607Ah for CSP
  try {
    Cia402Drive d{p};
    FAIL() << "CSP drive without a target position mapping accepted";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("607Ah"), std::string::npos) << e.what();
  }
  p = params();
  p.tpdos = servoloop::drivers::default_tpdos();
  p.tpdos[1].number = 1;
  EXPECT_THROW(Cia402Drive{p}, ConfigError);  // PDO number twice
  p = params();
  p.tpdos = servoloop::drivers::default_tpdos();
  p.tpdos[0].transmission_type = 250;
  EXPECT_THROW(Cia402Drive{p}, ConfigError);
  EXPECT_NO_THROW(Cia402Drive{params()});
}

TEST(Cia402Drive, DecodesCanopensTpdosIntoSiState) {
  Cia402Drive d{params()};
  EXPECT_EQ(d.protocol(), "cia402");
  for (const auto& c : cia402_golden().at("pdo")) {
    if (c.at("kind") != "tpdo") continue;
    Frame f = servoloop::test::frame_of(c.at("cob_id").get<std::uint32_t>(), servoloop::test::unhex(c.at("data")));
    ASSERT_EQ(d.handle(f), FrameResult::kFeedback) << c;
  }
  // canopen packed: statusword 0x0237 (Operation enabled), position -1, velocity 3 rev/s, torque -1500 per mille.
  EXPECT_EQ(d.drive_state(), c402::State::kOperationEnabled);
  EXPECT_TRUE(d.ready());
  EXPECT_NEAR(d.state().position_rad, -2 * std::numbers::pi / 65536, 1e-15);
  EXPECT_NEAR(d.state().velocity_rad_s, 3 * 2 * std::numbers::pi, 1e-12);
  EXPECT_NEAR(d.state().torque_nm, -1.5, 1e-12);
  EXPECT_EQ(d.feedback_count(), 2u);
  EXPECT_EQ(d.state().error_code, 0);
}

TEST(Cia402Drive, RoutesByCobIdAndCountsMalformed) {
  Cia402Drive d{params()};
  EXPECT_EQ(d.handle(tpdo1(0x0237, 0, 6)), FrameResult::kNotMine);  // node 6
  Frame ext = tpdo1(0x0237, 0);
  ext.extended = true;
  EXPECT_EQ(d.handle(ext), FrameResult::kNotMine);
  EXPECT_EQ(d.handle(Frame::classic(0x605, std::array<std::uint8_t, 8>{})), FrameResult::kNotMine);  // SDO request
  Frame short_pdo = tpdo1(0x0237, 0);
  short_pdo.len = 4;
  EXPECT_EQ(d.handle(short_pdo), FrameResult::kMalformed);
  EXPECT_EQ(d.handle(Frame::classic(0x705, std::array<std::uint8_t, 2>{5, 5})), FrameResult::kMalformed);
  EXPECT_EQ(d.handle(Frame::classic(0x085, std::array<std::uint8_t, 3>{})), FrameResult::kMalformed);
  EXPECT_EQ(d.counters().malformed, 3u);
  EXPECT_EQ(d.feedback_count(), 0u);
}

TEST(Cia402Drive, EnableStepsThroughTheStateMachineFromWhatItSees) {
  Cia402Drive d{params()};
  EXPECT_EQ(d.max_frames_per_call(), 1u);
  std::array<Frame, 1> out{};
  const std::pair<State, std::uint16_t> steps[] = {
      {c402::State::kSwitchOnDisabled, 0x06}, {c402::State::kReadyToSwitchOn, 0x07},
      {c402::State::kSwitchedOn, 0x0F},       {c402::State::kOperationEnabled, 0x0F}};
  for (const auto& [state, cw] : steps) {
    ASSERT_EQ(d.handle(tpdo1(c402::encode_state(state), 1000)), FrameResult::kFeedback);
    ASSERT_EQ(d.encode_enable(out), 1u);
    const auto [sent, target] = rpdo1(out[0]);
    EXPECT_EQ(sent, cw) << c402::state_name(state);
    EXPECT_EQ(target, 1000);  // holds the actual position while enabling
  }
  // From Fault: fault reset, then 0 (an edge each time), then on toward enabled.
  ASSERT_EQ(d.handle(tpdo1(c402::encode_state(c402::State::kFault), 1000)), FrameResult::kFeedback);
  EXPECT_EQ(d.state().error_code & 0x01, 0x01);
  d.encode_enable(out);
  EXPECT_EQ(rpdo1(out[0]).first, 0x80);
  d.encode_enable(out);
  EXPECT_EQ(rpdo1(out[0]).first, 0x00);
  // encode_command never resets a fault.
  d.encode_command(JointCommand{}, out);
  EXPECT_EQ(rpdo1(out[0]).first & 0x80, 0);
  EXPECT_EQ(d.encode_enable({}), 0u);  // no room: nothing half-written
}

TEST(Cia402Drive, DisableStepsBackDown) {
  Cia402Drive d{params()};
  std::array<Frame, 1> out{};
  d.handle(tpdo1(c402::encode_state(State::kOperationEnabled), 0));
  d.encode_disable(out);
  EXPECT_EQ(rpdo1(out[0]).first, 0x07);
  d.handle(tpdo1(c402::encode_state(State::kSwitchedOn), 0));
  d.encode_disable(out);
  EXPECT_EQ(rpdo1(out[0]).first, 0x06);
  d.handle(tpdo1(c402::encode_state(State::kReadyToSwitchOn), 0));
  d.encode_disable(out);
  EXPECT_EQ(rpdo1(out[0]).first, 0x00);
}

TEST(Cia402Drive, CommandTargetsPerModeInDriveUnits) {
  const double pi = std::numbers::pi;
  struct Case {
    c402::Mode mode;
    JointCommand cmd;
    std::int32_t target;
  } cases[] = {
      {c402::Mode::kCyclicSyncPosition, {pi / 2, 0, 0, 0, 0}, 16384},
      {c402::Mode::kCyclicSyncVelocity, {0, -pi, 0, 0, 0}, -32768},
      {c402::Mode::kCyclicSyncTorque, {0, 0, 0, 0, 0.25}, 250},
  };
  for (const auto& c : cases) {
    Cia402Drive d{params(c.mode)};
    std::array<Frame, 1> out{};
    // Not yet enabled: the target holds (actual position / zero).
    d.handle(tpdo1(c402::encode_state(State::kSwitchedOn), 77));
    d.encode_command(c.cmd, out);
    EXPECT_EQ(rpdo1(out[0]).second, c.mode == c402::Mode::kCyclicSyncPosition ? 77 : 0);
    d.handle(tpdo1(c402::encode_state(State::kOperationEnabled), 77));
    d.encode_command(c.cmd, out);
    EXPECT_EQ(rpdo1(out[0]), std::make_pair(std::uint16_t{0x0F}, c.target)) << c402::mode_name(c.mode);
    // NaN in a used field: hold and count.
    JointCommand bad = c.cmd;
    bad.position_rad = bad.velocity_rad_s = bad.torque_nm = std::nan("");
    d.encode_command(bad, out);
    EXPECT_EQ(rpdo1(out[0]).second, c.mode == c402::Mode::kCyclicSyncPosition ? 77 : 0);
    EXPECT_EQ(d.counters().non_finite_commands, 1u);
  }
}

TEST(Cia402Drive, EmcySetsTheErrorRegisterUntilErrorReset) {
  Cia402Drive d{params()};
  for (const auto& c : cia402_golden().at("emcy")) {
    ASSERT_EQ(d.handle(golden_frame(c.at("frames")[0])), FrameResult::kFeedback);
    EXPECT_EQ(d.state().error_code, c.at("register").get<int>());
    ASSERT_TRUE(d.last_emcy().has_value());
    EXPECT_EQ(d.last_emcy()->error_code, c.at("code").get<int>());
  }
  EXPECT_EQ(d.counters().emcys, 4u);
}

TEST(Cia402Drive, HeartbeatTimeoutAndBootUp) {
  auto p = params();
  p.heartbeat_ms = 10;  // consumer timeout 30 ms
  Cia402Drive d{p};
  EXPECT_FALSE(d.heartbeat_expired(1'000'000'000));  // none seen yet
  Frame hb = Frame::classic(0x705, std::array<std::uint8_t, 1>{0x05});
  hb.timestamp_ns = 1'000'000'000;
  ASSERT_EQ(d.handle(hb), FrameResult::kFeedback);
  EXPECT_EQ(d.nmt_state(), co::NmtState::kOperational);
  EXPECT_FALSE(d.heartbeat_expired(1'029'000'000));
  EXPECT_TRUE(d.heartbeat_expired(1'031'000'000));
  d.handle(tpdo1(c402::encode_state(State::kOperationEnabled), 0));
  Frame boot = Frame::classic(0x705, std::array<std::uint8_t, 1>{0x00});
  d.handle(boot);
  EXPECT_EQ(d.counters().boot_ups, 1u);
  EXPECT_FALSE(d.drive_state().has_value());  // the node restarted
}

TEST(Cia402Drive, CycleMethodsAllocateNothing) {
  Cia402Drive d{params()};
  const Frame f = tpdo1(c402::encode_state(State::kOperationEnabled), 5);
  const Frame e = golden_frame(cia402_golden().at("emcy")[0].at("frames")[0]);
  std::array<Frame, 1> out{};
  servoloop::test::AllocationGuard g;
  for (int i = 0; i < 100; ++i) {
    d.handle(f);
    d.handle(e);
    d.encode_enable(out);
    d.encode_command(JointCommand{0.1 * i, 0, 0, 0, 0}, out);
    d.encode_disable(out);
  }
  EXPECT_EQ(g.count(), 0u);
}

// ---- SdoClient against a scripted server --------------------------------------------------------

namespace {

struct ScriptedServer {
  VirtualBusHub hub;
  VirtualBus client_bus{hub};
  VirtualBus server_bus{hub};
  int requests = 0;
  Frame reply{};
  bool answer = true;

  void serve() {
    std::array<Frame, 8> rx{};
    const std::size_t n = server_bus.receive(rx);
    for (std::size_t i = 0; i < n; ++i) {
      if (rx[i].id != 0x605) continue;
      ++requests;
      if (answer) server_bus.send(reply);
    }
  }
};

}  // namespace

TEST(SdoClient, TimesOutAfterTheRetriesNamingNodeAndObject) {
  ScriptedServer s;
  s.answer = false;
  co::SdoClientParams p;
  p.timeout_ns = 5'000'000;
  p.retries = 2;
  p.poll = [&] { s.serve(); };
  co::SdoClient c(s.client_bus, 5, p);
  try {
    c.upload(0x6041, 0);
    FAIL() << "no timeout";
  } catch (const TimeoutError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("node 5"), std::string::npos) << what;
    EXPECT_NE(what.find("6041h:00"), std::string::npos) << what;
    EXPECT_NE(what.find("3 attempts"), std::string::npos) << what;
  }
  s.serve();
  EXPECT_EQ(s.requests, 4);  // 3 attempts + the final abort
  EXPECT_EQ(c.counters().timeouts, 3u);
}

TEST(SdoClient, AbortsBecomeProtocolErrorsWithTheStandardText) {
  for (const char* name : {"abort_no_object", "abort_read_only"}) {
    ScriptedServer s;
    for (const auto& c : cia402_golden().at("sdo")) {
      if (c.at("name") == name) s.reply = golden_frame(c.at("frames").back());
    }
    co::SdoClientParams p;
    p.poll = [&] { s.serve(); };
    co::SdoClient c(s.client_bus, 5, p);
    try {
      if (std::string(name) == "abort_no_object") {
        c.upload(0x1234, 0);
      } else {
        c.write<std::uint32_t>(0x1000, 0, 1);
      }
      FAIL() << name;
    } catch (const ProtocolError& e) {
      const std::string what = e.what();
      const bool no_object = std::string(name) == "abort_no_object";
      EXPECT_NE(what.find(no_object ? "0x06020000" : "0x06010002"), std::string::npos) << what;
      EXPECT_NE(what.find(no_object ? "Object does not exist" : "read only"), std::string::npos) << what;
      EXPECT_NE(what.find(no_object ? "1234h:00" : "1000h:00"), std::string::npos) << what;
    }
    EXPECT_EQ(s.requests, 1);  // aborts are not retried
  }
}

TEST(SdoClient, RejectsBadParameters) {
  VirtualBusHub hub;
  VirtualBus bus{hub};
  EXPECT_THROW(co::SdoClient(bus, 0), ConfigError);
  EXPECT_THROW(co::SdoClient(bus, 128), ConfigError);
  co::SdoClientParams p;
  p.timeout_ns = 0;
  EXPECT_THROW(co::SdoClient(bus, 5, p), ConfigError);
}
