// The axis watchdog over CAN: odrive::EndpointClient / set_up_watchdog and the protocol row's
// set_up against SimulatedOdriveAxis on a VirtualBus (version check, writes, read-back, silent
// node, mismatches), the watchdog tripping only once enabled over CAN, and OdriveDrive's enable
// rounds, ready() and power_state() against the axis.
#include <gtest/gtest.h>

#include <array>
#include <string>

#include "servoloop/can/virtual_bus.hpp"
#include "servoloop/core/error.hpp"
#include "servoloop/drivers/odrive_drive.hpp"
#include "servoloop/drivers/odrive_endpoint_client.hpp"
#include "servoloop/drivers/protocols.hpp"
#include "servoloop/sim/simulated_odrive_axis.hpp"

namespace od = servoloop::drivers::odrive;
using servoloop::JointCommand;
using servoloop::TimeoutError;
using servoloop::can::Frame;
using servoloop::can::VirtualBus;
using servoloop::can::VirtualBusHub;
using servoloop::drivers::FrameResult;
using servoloop::drivers::OdriveCommandMode;
using servoloop::drivers::OdriveDrive;
using servoloop::drivers::OdriveDriveParams;
using servoloop::drivers::PowerState;
using servoloop::sim::DcMotorParams;
using servoloop::sim::SimulatedOdriveAxis;
using servoloop::sim::SimulatedOdriveParams;

namespace {

constexpr std::int64_t kSubstepNs = 100'000;
constexpr std::int64_t kCycleNs = 1'000'000;

DcMotorParams plant() {
  DcMotorParams m;
  m.rotor_inertia = 1e-4;
  m.gear_ratio = 2.0;
  m.load_inertia = 1e-3;
  return m;
}

SimulatedOdriveParams axis_params() {
  SimulatedOdriveParams p;
  p.node_id = 3;
  p.encoder_period_ns = 1'000'000;
  return p;
}

OdriveDriveParams drive_params(std::uint32_t timeout_ms = 50) {
  OdriveDriveParams p;
  p.node_id = 3;
  p.gear_ratio = 2.0;
  p.watchdog_timeout_ms = timeout_ms;
  return p;
}

/// A VirtualBus whose wait_readable lets the simulated axis run first, so code that blocks on a
/// real bus (the protocol row's set_up) runs in lockstep.
class LockstepBus final : public servoloop::can::Bus {
 public:
  LockstepBus(VirtualBus& inner, std::function<void()> serve) : inner_(inner), serve_(std::move(serve)) {}
  servoloop::can::SendStatus send(const Frame& f) noexcept override { return inner_.send(f); }
  std::size_t receive(std::span<Frame> out) noexcept override { return inner_.receive(out); }
  bool wait_readable(std::int64_t) noexcept override {
    serve_();
    return inner_.pending() > 0;
  }
  servoloop::can::BusCounters counters() const noexcept override { return inner_.counters(); }
  int last_error() const noexcept override { return inner_.last_error(); }

 private:
  VirtualBus& inner_;
  std::function<void()> serve_;
};

struct Rig {
  explicit Rig(SimulatedOdriveParams p = axis_params(), OdriveDriveParams d = drive_params())
      : axis(p, plant()), drive(d) {}

  /// The axis handles what reached it and runs one control period.
  void serve() {
    std::array<Frame, 64> rx{};
    const std::size_t n = sim.receive(rx);
    for (std::size_t i = 0; i < n; ++i) {
      if (silent) continue;
      const auto r = axis.handle(rx[i], now_ns, out);
      for (std::size_t k = 0; k < r.replies; ++k) (void)sim.send(out[k]);
    }
    for (std::int64_t t = 0; t < kCycleNs; t += kSubstepNs) {
      now_ns += kSubstepNs;
      hub.set_time_ns(now_ns);
      const std::size_t m = axis.step(1e-9 * kSubstepNs, now_ns, out);
      for (std::size_t k = 0; k < m && !silent; ++k) (void)sim.send(out[k]);
    }
  }

  od::EndpointClient client() {
    od::EndpointClientParams p;
    p.timeout_ns = 20'000'000;
    p.retries = 1;
    p.poll = [this] { serve(); };
    p.on_frame = [this](const Frame& f) { (void)drive.handle(f); };
    return od::EndpointClient(host, 3, p);
  }

  /// One control round: read, then the drive's enable round (or a command), then the axis runs.
  std::size_t round(const JointCommand* cmd = nullptr) {
    std::array<Frame, 64> rx{};
    const std::size_t n = host.receive(rx);
    for (std::size_t i = 0; i < n; ++i) (void)drive.handle(rx[i]);
    std::array<Frame, 3> tx{};
    const std::size_t m = cmd ? drive.encode_command(*cmd, tx) : drive.encode_enable(tx);
    for (std::size_t i = 0; i < m; ++i) EXPECT_EQ(host.send(tx[i]), servoloop::can::SendStatus::kOk);
    serve();
    return m;
  }

  int enable(int max_rounds = 50) {
    for (int i = 0; i < max_rounds; ++i) {
      if (drive.ready()) return i;
      round();
    }
    return -1;
  }

  VirtualBusHub hub{};
  VirtualBus host{hub};
  VirtualBus sim{hub};
  SimulatedOdriveAxis axis;
  OdriveDrive drive;
  std::int64_t now_ns = 0;
  bool silent = false;
  std::array<Frame, 8> out{};
};

}  // namespace

TEST(OdriveWatchdogSetUp, SimulatedAxisStartsWithTheFirmwareDefaultWatchdogOff) {
  Rig rig;
  EXPECT_FALSE(rig.axis.watchdog_enabled());
  EXPECT_EQ(rig.axis.watchdog_timeout_s(), 0.0F);
  auto c = rig.client();
  const od::Version v = c.read_version();
  EXPECT_EQ(od::firmware_of(v), (od::FirmwareVersion{0, 6, 10}));
  EXPECT_EQ(od::hardware_of(v), (od::HardwareVersion{6, 2, 0}));
  EXPECT_EQ(od::sdo_u32(c.read(201)), 0u);
  EXPECT_EQ(od::sdo_float(c.read(200)), 0.0F);
}

TEST(OdriveWatchdogSetUp, WritesTimeoutAndEnableAndReadsThemBack) {
  Rig rig;
  auto c = rig.client();
  const auto check = od::set_up_watchdog(c, od::EndpointIds{}, 50);
  EXPECT_TRUE(check.confirmed) << check.detail;
  EXPECT_EQ(check.detail, "axis watchdog 0.05 s enabled, read back (firmware 0.6.10, endpoints 200/201)");
  EXPECT_TRUE(rig.axis.watchdog_enabled());
  EXPECT_EQ(rig.axis.watchdog_timeout_s(), 0.05F);
  EXPECT_EQ(rig.axis.counters().sdo_writes, 2u);
  EXPECT_EQ(rig.axis.counters().sdo_reads, 2u);
}

TEST(OdriveWatchdogSetUp, ProtocolRowSetsUpOverABlockingBusAndHandsOtherFramesOn) {
  Rig rig;
  LockstepBus bus(rig.host, [&rig] { rig.serve(); });
  const auto* row = servoloop::drivers::find_protocol("odrive");
  ASSERT_NE(row, nullptr);
  servoloop::drivers::DriveSpec spec;
  spec.node_id = 3;
  spec.settings.timeout_ms = 120;
  const auto drive = row->make_drive(spec);
  std::size_t others = 0;
  const auto check = row->set_up(bus, *drive, [&others](const Frame&) { ++others; });
  EXPECT_TRUE(check.confirmed) << check.detail;
  EXPECT_NE(check.detail.find("0.12 s"), std::string::npos) << check.detail;
  EXPECT_EQ(rig.axis.watchdog_timeout_s(), 0.12F);
  EXPECT_GT(others, 0u);  // the axis's cyclic heartbeat and estimates while set-up waited
}

TEST(OdriveWatchdogSetUp, AnotherFirmwareVersionIsRefusedWithoutWriting) {
  SimulatedOdriveParams p = axis_params();
  p.firmware = {0, 6, 11};
  Rig rig(p);
  auto c = rig.client();
  const auto check = od::set_up_watchdog(c, od::EndpointIds{}, 50);
  EXPECT_FALSE(check.confirmed);
  EXPECT_NE(check.detail.find("odrive node 3"), std::string::npos) << check.detail;
  EXPECT_NE(check.detail.find("firmware 0.6.11"), std::string::npos) << check.detail;
  EXPECT_NE(check.detail.find("0.6.10"), std::string::npos) << check.detail;
  EXPECT_EQ(rig.axis.counters().sdo_writes, 0u);
  EXPECT_FALSE(rig.axis.watchdog_enabled());
}

TEST(OdriveWatchdogSetUp, ConfirmedWritesOfNewerFirmwareAreAwaited) {
  SimulatedOdriveParams p = axis_params();
  p.firmware = {0, 6, 11};
  Rig rig(p);
  od::EndpointIds ep;
  ep.firmware = {0, 6, 11};  // as if the ids came from 0.6.11's flat_endpoints.json
  auto c = rig.client();
  const auto check = od::set_up_watchdog(c, ep, 50);
  EXPECT_TRUE(check.confirmed) << check.detail;
  EXPECT_EQ(c.counters().replies, 5u);  // version, two write confirmations, two reads
}

TEST(OdriveWatchdogSetUp, ReadBackMismatchIsNotConfirmed) {
  // The axis serves other ids than the host believes: the writes go nowhere, reads of the real
  // ids show the defaults.
  SimulatedOdriveParams p = axis_params();
  p.endpoints.watchdog_timeout_id = 300;
  p.endpoints.enable_watchdog_id = 201;
  Rig rig(p);
  od::EndpointIds host;
  host.watchdog_timeout_id = 201;  // writes 0.05 f32 into the bool, reads it back as a bool
  host.enable_watchdog_id = 201;
  auto c = rig.client();
  const auto check = od::set_up_watchdog(c, host, 50);
  EXPECT_FALSE(check.confirmed);
  EXPECT_NE(check.detail.find("reads back"), std::string::npos) << check.detail;
}

TEST(OdriveWatchdogSetUp, UnknownEndpointGetsNoReplyAndTheReadTimesOutNamingIt) {
  Rig rig;
  auto c = rig.client();
  try {
    (void)c.read(999);
    ADD_FAILURE() << "read of an unknown endpoint returned";
  } catch (const TimeoutError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("odrive node 3"), std::string::npos) << what;
    EXPECT_NE(what.find("endpoint 999"), std::string::npos) << what;
    EXPECT_NE(what.find("2 attempts"), std::string::npos) << what;
  }
  EXPECT_EQ(rig.axis.counters().sdo_unknown, 2u);
}

TEST(OdriveWatchdogSetUp, SilentNodeThrowsTimeoutErrorNamingNodeAndRequest) {
  Rig rig;
  rig.silent = true;
  auto c = rig.client();
  try {
    (void)od::set_up_watchdog(c, od::EndpointIds{}, 50);
    ADD_FAILURE() << "set-up of a silent node returned";
  } catch (const TimeoutError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("odrive node 3"), std::string::npos) << what;
    EXPECT_NE(what.find("Get_Version"), std::string::npos) << what;
  }
}

TEST(OdriveWatchdogSetUp, WatchdogTripsOnlyAfterBeingEnabledOverCan) {
  Rig rig;
  ASSERT_GE(rig.enable(), 0);
  JointCommand zero;
  for (int i = 0; i < 20; ++i) rig.round(&zero);
  // Commands stop; the firmware default (watchdog off) keeps the axis armed.
  for (int i = 0; i < 300; ++i) rig.serve();
  EXPECT_TRUE(rig.axis.enabled());
  EXPECT_EQ(rig.axis.counters().watchdog_trips, 0u);

  auto c = rig.client();
  ASSERT_TRUE(od::set_up_watchdog(c, od::EndpointIds{}, 50).confirmed);
  for (int i = 0; i < 20; ++i) rig.round(&zero);
  EXPECT_TRUE(rig.axis.enabled());
  for (int i = 0; i < 45; ++i) rig.serve();  // within 50 ms
  EXPECT_TRUE(rig.axis.enabled());
  for (int i = 0; i < 10; ++i) rig.serve();
  EXPECT_FALSE(rig.axis.enabled());
  EXPECT_TRUE(rig.axis.timed_out());
  EXPECT_EQ(rig.axis.counters().watchdog_trips, 1u);
  for (int i = 0; i < 150; ++i) rig.round(&zero);  // a heartbeat reaches the drive
  EXPECT_EQ(rig.drive.power_state(), PowerState::kFault);
  EXPECT_EQ(rig.drive.state().error_code, OdriveDrive::kWatchdogExpiredErrorCode);

  // Reboot: CAN-written configuration is not saved, the watchdog is off again.
  std::array<Frame, 1> f{};
  od::encode(3, od::Message{od::Reboot{}}, f[0]);
  ASSERT_EQ(rig.host.send(f[0]), servoloop::can::SendStatus::kOk);
  rig.serve();
  EXPECT_FALSE(rig.axis.watchdog_enabled());
}

TEST(OdriveWatchdogEnable, RoundsAreIdempotentUntilAHeartbeatShowsClosedLoop) {
  SimulatedOdriveParams p = axis_params();
  p.heartbeat_period_ns = 0;  // only RTR answers: the rounds must ask for the state
  Rig rig(p);
  EXPECT_EQ(rig.drive.power_state(), PowerState::kUnknown);
  EXPECT_FALSE(rig.drive.ready());
  EXPECT_EQ(rig.round(), 3u);  // Clear_Errors, Set_Controller_Mode, Set_Axis_State
  EXPECT_EQ(rig.round(), 1u);  // a remote Heartbeat request only
  const int rounds = rig.enable();
  ASSERT_GE(rounds, 0);
  EXPECT_TRUE(rig.drive.ready());
  EXPECT_EQ(rig.drive.power_state(), PowerState::kEnabled);
  EXPECT_EQ(rig.drive.counters().enable_sequences, 1u);
  EXPECT_EQ(rig.axis.counters().state_requests, 1u);  // closed loop was requested once
  EXPECT_EQ(rig.round(), 0u);                         // ready: nothing more to send
}

TEST(OdriveWatchdogEnable, ARefusedEnableIsResentAndASilentOneAfterTheRoundBound) {
  Rig rig;
  ASSERT_GE(rig.enable(), 0);
  // An estop on the axis (not through the drive) disarms it with an error.
  std::array<Frame, 1> f{};
  od::encode(3, od::Message{od::Estop{}}, f[0]);
  ASSERT_EQ(rig.sim.send(f[0]), servoloop::can::SendStatus::kOk);  // delivered to the host, not the axis
  rig.axis.handle(f[0], rig.now_ns, rig.out);
  JointCommand zero;
  for (int i = 0; i < 250 && rig.drive.power_state() != PowerState::kFault; ++i) rig.round(&zero);
  ASSERT_EQ(rig.drive.power_state(), PowerState::kFault);
  EXPECT_FALSE(rig.drive.ready());
  // The heartbeat IDLE + ESTOP_REQUESTED after the enable makes the next round resend it all.
  EXPECT_EQ(rig.round(), 3u);
  ASSERT_GE(rig.enable(), 0);
  EXPECT_EQ(rig.drive.power_state(), PowerState::kEnabled);
  EXPECT_EQ(rig.drive.counters().enable_sequences, 2u);

  // A node that never answers: the full sequence again every kEnableRetryRounds rounds.
  OdriveDrive lone{drive_params()};
  std::array<Frame, 3> tx{};
  std::size_t full = 0;
  for (std::uint32_t i = 0; i < 2 * (OdriveDrive::kEnableRetryRounds + 1) + 1; ++i) {
    full += lone.encode_enable(tx) == 3 ? 1 : 0;
  }
  EXPECT_EQ(full, 3u);
  EXPECT_EQ(lone.counters().foreign, 0u);
}
