// Our CANopen master (SdoClient, setup_cia402_node, Cia402Drive) against our simulated CiA 402
// drive in lockstep over a VirtualBus; and the simulated drive's SDO server against the Python
// canopen library's LocalNode: the same requests (captured from canopen's client) must get the
// same answers byte for byte (tests/data/cia402_golden.json).
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <memory>
#include <numbers>
#include <random>
#include <string>

#include "../drivers/test_cia402_golden.hpp"
#include "alloc_counter.hpp"
#include "servoloop/can/virtual_bus.hpp"
#include "servoloop/core/error.hpp"
#include "servoloop/drivers/canopen_master.hpp"
#include "servoloop/drivers/canopen_sdo_client.hpp"
#include "servoloop/drivers/cia402_drive.hpp"
#include "servoloop/sim/cia402_spec.hpp"
#include "servoloop/sim/sim_config.hpp"
#include "servoloop/sim/simulated_cia402_drive.hpp"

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
using servoloop::JointCommand;
using servoloop::sim::DcMotorParams;
using servoloop::sim::SimulatedCia402Drive;
using servoloop::sim::SimulatedCia402DriveParams;
using servoloop::test::cia402_golden;
using servoloop::test::golden_frame;
using State = c402::State;

namespace {

constexpr std::int64_t kSubstepNs = 100'000;   // plant integration step
constexpr std::int64_t kPeriodNs = 1'000'000;  // control period (one SYNC each)

DcMotorParams frictionless() {
  DcMotorParams m;
  m.rotor_inertia = 1e-3;
  m.load_inertia = 1e-2;
  m.torque_limit = 3.0;
  return m;
}

SimulatedCia402DriveParams sim_params(std::uint8_t node = 5) {
  SimulatedCia402DriveParams p;
  p.node_id = node;
  return p;
}

/// Master and simulated drive on one hub; the drive is served after every send and integrated
/// in fixed sub-steps, so runs are reproducible.
struct Rig {
  VirtualBusHub hub;
  VirtualBus master{hub};
  VirtualBus drive_bus{hub};
  SimulatedCia402Drive sim;
  std::int64_t now_ns = 0;
  std::array<Frame, 8> out{};
  bool drive_alive = true;

  explicit Rig(const SimulatedCia402DriveParams& p = sim_params(), const DcMotorParams& m = frictionless(),
               double position_rad = 0.0)
      : sim(p, m, position_rad) {
    advance(kSubstepNs);  // boot-up
  }

  void send_all(std::size_t n) {
    for (std::size_t i = 0; i < n; ++i) ASSERT_EQ(drive_bus.send(out[i]), servoloop::can::SendStatus::kOk);
  }

  void serve() {
    std::array<Frame, 16> rx{};
    const std::size_t n = drive_bus.receive(rx);
    for (std::size_t i = 0; i < n && drive_alive; ++i) send_all(sim.handle(rx[i], now_ns, out).replies);
  }

  void advance(std::int64_t dt_ns) {
    for (std::int64_t t = 0; t < dt_ns; t += kSubstepNs) {
      now_ns += kSubstepNs;
      hub.set_time_ns(now_ns);
      if (drive_alive) send_all(sim.step(1e-9 * kSubstepNs, now_ns, out));
    }
  }

  co::SdoClient sdo(std::uint8_t node = 5, std::int64_t timeout_ns = 20'000'000, Cia402Drive* d = nullptr) {
    co::SdoClientParams p;
    p.timeout_ns = timeout_ns;
    p.retries = 0;
    p.poll = [this] { serve(); };
    if (d != nullptr) p.on_frame = [d](const Frame& f) { d->handle(f); };
    return co::SdoClient(master, node, p);
  }

  void drain(Cia402Drive& d) {
    std::array<Frame, 32> rx{};
    std::size_t n = 0;
    while ((n = master.receive(rx)) > 0) {
      for (std::size_t i = 0; i < n; ++i) d.handle(rx[i]);
    }
  }

  /// One control cycle: read feedback, write RPDOs (enable or command) and SYNC, let the drive run.
  void cycle(Cia402Drive& d, const JointCommand* cmd = nullptr, bool sync_only = false) {
    drain(d);
    std::array<Frame, 5> tx{};
    std::size_t n = 0;
    if (!sync_only) n = cmd ? d.encode_command(*cmd, tx) : d.encode_enable(tx);
    co::encode_sync(tx[n++]);
    for (std::size_t i = 0; i < n; ++i) ASSERT_EQ(master.send(tx[i]), servoloop::can::SendStatus::kOk);
    serve();
    advance(kPeriodNs);
  }

  /// Enable cycles until the drive reports Operation Enabled (or give up after max_cycles).
  bool enable(Cia402Drive& d, int max_cycles = 20) {
    for (int i = 0; i < max_cycles && !d.ready(); ++i) cycle(d);
    return d.ready();
  }

  void configure(Cia402Drive& d) {
    auto client = sdo(d.params().node_id, 20'000'000, &d);
    servoloop::drivers::setup_cia402_node(master, client, d);
    serve();  // the NMT start
  }
};

Cia402DriveParams host(c402::Mode mode, std::uint8_t node = 5) {
  Cia402DriveParams p;
  p.node_id = node;
  p.mode = mode;
  p.heartbeat_ms = 10;
  return p;
}

}  // namespace

TEST(SimulatedCia402Sdo, AnswersCanopensClientExactlyAsCanopensLocalNode) {
  Rig rig;
  std::size_t compared = 0;
  for (const auto& c : cia402_golden().at("sdo")) {
    std::vector<std::string> ours, theirs;
    for (const auto& j : c.at("frames")) {
      const Frame f = golden_frame(j);
      if (f.id == co::kSdoResponseBase + 5) {
        theirs.push_back(j.at("data"));
        continue;
      }
      const auto r = rig.sim.handle(f, rig.now_ns, rig.out);
      EXPECT_TRUE(r.mine);
      for (std::size_t i = 0; i < r.replies; ++i) ours.push_back(servoloop::test::tohex(rig.out[i].payload()));
    }
    EXPECT_EQ(ours, theirs) << c.at("name");
    compared += theirs.size();
  }
  EXPECT_GE(compared, 20u);
}

TEST(SimulatedCia402Sdo, SdoClientRoundTripsExpeditedAndSegmented) {
  Rig rig;
  auto sdo = rig.sdo();
  EXPECT_EQ(sdo.read<std::uint32_t>(0x1000, 0), c402::kDeviceTypeServo);
  EXPECT_EQ(sdo.read_string(0x1008, 0), SimulatedCia402Drive::kDeviceNameText);  // segmented, 39 bytes
  EXPECT_EQ(sdo.read_string(0x100A, 0), SimulatedCia402Drive::kSoftwareVersionText);
  const std::string label = "left knee, joint 3 of 12";
  sdo.download(servoloop::sim::kCia402UserLabelIndex, 0,
               std::span<const std::uint8_t>(reinterpret_cast<const std::uint8_t*>(label.data()), label.size()));
  EXPECT_EQ(sdo.read_string(servoloop::sim::kCia402UserLabelIndex, 0), label);
  sdo.write<std::uint16_t>(c402::od::kMaxTorque, 0, 1234);
  EXPECT_EQ(sdo.read<std::uint16_t>(c402::od::kMaxTorque, 0), 1234);
  sdo.write<std::int8_t>(c402::od::kModesOfOperation, 0, 9);
  EXPECT_EQ(sdo.read<std::int8_t>(c402::od::kModesDisplay, 0), 9);
  EXPECT_EQ(sdo.read<std::uint32_t>(0x1018, 4), 5u);  // serial number = node id
  EXPECT_EQ(rig.sim.counters().sdo_aborts, 0u);
}

TEST(SimulatedCia402Sdo, AbortsWithTheStandardCodes) {
  Rig rig;
  auto sdo = rig.sdo();
  const auto expect_abort = [&](auto&& fn, const char* code) {
    try {
      fn();
      ADD_FAILURE() << "no abort, expected " << code;
    } catch (const ProtocolError& e) {
      EXPECT_NE(std::string(e.what()).find(code), std::string::npos) << e.what();
    }
  };
  expect_abort([&] { sdo.upload(0x1234, 0); }, "0x06020000");
  expect_abort([&] { sdo.upload(0x1018, 7); }, "0x06090011");
  expect_abort([&] { sdo.write<std::uint16_t>(c402::od::kStatusword, 0, 0); }, "0x06010002");
  expect_abort([&] { sdo.write<std::uint32_t>(0x1000, 0, 0); }, "0x06010002");
  expect_abort([&] { sdo.write<std::uint32_t>(c402::od::kControlword, 0, 0); }, "0x06070010");
  expect_abort([&] { sdo.write<std::int8_t>(c402::od::kModesOfOperation, 0, 3); }, "0x06090030");
  // Mapping while the PDO is valid, then a mapping of an object that cannot be mapped.
  expect_abort([&] { sdo.write<std::uint8_t>(0x1600, 0, 1); }, "0x08000022");
  sdo.write<std::uint32_t>(0x1400, 1, 0x80000205);
  sdo.write<std::uint8_t>(0x1600, 0, 0);
  sdo.write<std::uint32_t>(0x1600, 1, co::encode_map_entry({c402::od::kFollowingErrorWindow, 0, 32}));
  expect_abort([&] { sdo.write<std::uint8_t>(0x1600, 0, 1); }, "0x06040041");
  sdo.write<std::uint32_t>(0x1600, 1, co::encode_map_entry({c402::od::kStatusword, 0, 16}));  // read-only in an RPDO
  expect_abort([&] { sdo.write<std::uint8_t>(0x1600, 0, 1); }, "0x06040041");
  for (std::uint8_t k = 1; k <= 3; ++k) {
    sdo.write<std::uint32_t>(0x1600, k, co::encode_map_entry({c402::od::kTargetPosition, 0, 32}));
  }
  expect_abort([&] { sdo.write<std::uint8_t>(0x1600, 0, 3); }, "0x06040042");  // 12 bytes
  EXPECT_EQ(rig.sim.counters().sdo_aborts, 10u);
}

TEST(SimulatedCia402Lockstep, SetupConfiguresThePdosAndStartsTheNode) {
  Rig rig;
  auto p = host(c402::Mode::kCyclicSyncVelocity);
  p.rpdos = servoloop::drivers::default_rpdos(c402::Mode::kCyclicSyncVelocity);
  p.rpdos[0].mapping.add({c402::od::kTorqueOffset, 0, 16});
  Cia402Drive d{p};
  rig.configure(d);
  EXPECT_EQ(rig.sim.nmt_state(), co::NmtState::kOperational);
  EXPECT_EQ(rig.sim.object(0x1600, 0), 3u);
  EXPECT_EQ(rig.sim.object(0x1600, 2), 0x60FF0020u);
  EXPECT_EQ(rig.sim.object(0x1600, 3), 0x60B20010u);
  EXPECT_EQ(rig.sim.object(0x1400, 1), 0x205u);
  EXPECT_EQ(rig.sim.object(0x1400, 2), 1u);  // synchronous
  EXPECT_EQ(rig.sim.object(0x1A01, 1), 0x606C0020u);
  EXPECT_EQ(rig.sim.object(c402::od::kModesDisplay, 0), 9u);
  EXPECT_EQ(rig.sim.object(0x1017, 0), 10u);
}

TEST(SimulatedCia402Lockstep, ReachesOperationEnabledFromBootAndMovesInEachMode) {
  const double pi = std::numbers::pi;
  const double j = frictionless().joint_inertia();
  {
    Rig rig;
    Cia402Drive d{host(c402::Mode::kCyclicSyncPosition)};
    rig.configure(d);
    ASSERT_TRUE(rig.enable(d));
    EXPECT_EQ(rig.sim.drive_state(), State::kOperationEnabled);
    const JointCommand cmd{pi / 3, 0, 0, 0, 0};
    for (int i = 0; i < 2000; ++i) rig.cycle(d, &cmd);
    EXPECT_NEAR(rig.sim.position_rad(), pi / 3, 1e-3);
    EXPECT_NEAR(d.state().position_rad, pi / 3, 1e-3);  // as the TPDO reported it
  }
  {
    Rig rig;
    Cia402Drive d{host(c402::Mode::kCyclicSyncVelocity)};
    rig.configure(d);
    ASSERT_TRUE(rig.enable(d));
    const JointCommand cmd{0, 2.0, 0, 0, 0};
    for (int i = 0; i < 500; ++i) rig.cycle(d, &cmd);  // 25 time constants of J / kv
    EXPECT_NEAR(rig.sim.velocity_rad_s(), 2.0, 1e-3);
    EXPECT_NEAR(d.state().velocity_rad_s, 2.0, 2e-3);
  }
  {
    Rig rig;
    Cia402Drive d{host(c402::Mode::kCyclicSyncTorque)};
    rig.configure(d);
    ASSERT_TRUE(rig.enable(d));
    const double v0 = rig.sim.velocity_rad_s();
    const JointCommand cmd{0, 0, 0, 0, 0.1};
    for (int i = 0; i < 200; ++i) rig.cycle(d, &cmd);
    // Free inertia under constant torque: dv = tau / J * t (torque quantised to 1 per mille).
    EXPECT_NEAR(rig.sim.velocity_rad_s() - v0, 0.1 / j * 0.2, 0.01 * 0.1 / j * 0.2);
    EXPECT_NEAR(d.state().torque_nm, 0.1, 1e-3);
  }
}

TEST(SimulatedCia402Lockstep, FaultLatchesUntilEnableResetsIt) {
  Rig rig;
  Cia402Drive d{host(c402::Mode::kCyclicSyncPosition)};
  rig.configure(d);
  ASSERT_TRUE(rig.enable(d));
  auto sdo = rig.sdo(5, 20'000'000, &d);  // the EMCY arrives while the client waits
  sdo.write<std::uint16_t>(servoloop::sim::kCia402InjectFaultIndex, 0, 0xFF01);
  const JointCommand hold{0, 0, 0, 0, 0};
  for (int i = 0; i < 5; ++i) rig.cycle(d, &hold);
  EXPECT_EQ(d.drive_state(), State::kFault);
  ASSERT_TRUE(d.last_emcy().has_value());
  EXPECT_EQ(d.last_emcy()->error_code, 0xFF01);
  EXPECT_EQ(d.state().error_code, 0x81);  // generic + manufacturer-specific
  for (int i = 0; i < 20; ++i) rig.cycle(d, &hold);  // commands never reset a fault
  EXPECT_EQ(rig.sim.drive_state(), State::kFault);
  ASSERT_TRUE(rig.enable(d));
  rig.cycle(d, &hold);
  EXPECT_EQ(d.last_emcy()->error_code, 0x0000);  // error reset
  EXPECT_EQ(d.state().error_code, 0);
  EXPECT_EQ(rig.sim.counters().faults, 1u);
}

TEST(SimulatedCia402Lockstep, FollowingErrorFaultsWithItsEmcy) {
  auto sp = sim_params();
  sp.following_error_window = 1000;  // increments: 0.1 rad
  sp.following_error_timeout_ms = 10;
  Rig rig(sp);
  Cia402Drive d{host(c402::Mode::kCyclicSyncPosition)};
  rig.configure(d);
  ASSERT_TRUE(rig.enable(d));
  const JointCommand far{3.0, 0, 0, 0, 0};  // the torque limit cannot follow this jump
  for (int i = 0; i < 50 && d.drive_state() != State::kFault; ++i) rig.cycle(d, &far);
  EXPECT_EQ(d.drive_state(), State::kFault);
  ASSERT_TRUE(d.last_emcy().has_value());
  EXPECT_EQ(d.last_emcy()->error_code, servoloop::sim::kEmcyFollowingError);
  EXPECT_EQ(d.state().error_code, 0x21);  // generic + device profile
}

TEST(SimulatedCia402Lockstep, MissingRpdosTimeOutIntoAFault) {
  auto sp = sim_params();
  sp.command_timeout_ns = 100'000'000;  // the non-standard RPDO timeout, off by default
  Rig rig(sp);
  Cia402Drive d{host(c402::Mode::kCyclicSyncVelocity)};
  rig.configure(d);
  ASSERT_TRUE(rig.enable(d));
  for (int i = 0; i < 90; ++i) rig.cycle(d, nullptr, true);  // SYNC only, no RPDO
  EXPECT_EQ(rig.sim.drive_state(), State::kOperationEnabled);
  for (int i = 0; i < 20; ++i) rig.cycle(d, nullptr, true);
  EXPECT_EQ(rig.sim.drive_state(), State::kFault);
  EXPECT_TRUE(rig.sim.timed_out());
  EXPECT_EQ(d.last_emcy()->error_code, servoloop::sim::kEmcyRpdoTimeout);
}

TEST(SimulatedCia402Lockstep, SilentNodeIsSeenByTheHeartbeatConsumer) {
  Rig rig;
  Cia402Drive d{host(c402::Mode::kCyclicSyncPosition)};
  rig.configure(d);
  ASSERT_TRUE(rig.enable(d));
  for (int i = 0; i < 50; ++i) rig.cycle(d);
  EXPECT_FALSE(d.heartbeat_expired(rig.now_ns));
  EXPECT_GE(d.counters().heartbeats, 4u);
  rig.drive_alive = false;  // the node goes silent
  for (int i = 0; i < 25; ++i) rig.cycle(d);
  EXPECT_FALSE(d.heartbeat_expired(rig.now_ns));
  for (int i = 0; i < 10; ++i) rig.cycle(d);
  EXPECT_TRUE(d.heartbeat_expired(rig.now_ns));  // > 3 periods of 10 ms
}

TEST(SimulatedCia402Lockstep, NmtStopsAndResetsTheNode) {
  Rig rig;
  Cia402Drive d{host(c402::Mode::kCyclicSyncPosition)};
  rig.configure(d);
  auto sdo = rig.sdo(5, 2'000'000);
  sdo.write<std::uint16_t>(c402::od::kMaxTorque, 0, 500);
  co::send_nmt(rig.master, co::NmtCommand::kStop, 5);
  rig.serve();
  EXPECT_EQ(rig.sim.nmt_state(), co::NmtState::kStopped);
  EXPECT_THROW(sdo.read<std::uint16_t>(c402::od::kMaxTorque, 0), TimeoutError);  // no SDO when stopped
  rig.drain(d);
  const auto boot_ups = d.counters().boot_ups;
  co::send_nmt(rig.master, co::NmtCommand::kResetNode, 0);  // broadcast
  rig.serve();
  rig.drain(d);
  EXPECT_EQ(d.counters().boot_ups, boot_ups + 1);
  EXPECT_EQ(rig.sim.nmt_state(), co::NmtState::kPreOperational);
  EXPECT_EQ(sdo.read<std::uint16_t>(c402::od::kMaxTorque, 0), 3000);  // back to its default
  EXPECT_EQ(rig.sim.object(0x1017, 0), 100u);
}

TEST(SimulatedCia402Lockstep, MalformedAndForeignFramesAreCountedOrIgnored) {
  Rig rig;
  Cia402Drive d{host(c402::Mode::kCyclicSyncPosition)};
  rig.configure(d);
  const auto before = rig.sim.counters();
  std::array<Frame, 8> out{};
  EXPECT_FALSE(rig.sim.handle(Frame::classic(0x606, std::array<std::uint8_t, 8>{0x40}), 0, out).mine);  // node 6
  const auto r = rig.sim.handle(Frame::classic(0x605, std::array<std::uint8_t, 8>{0xC0}), 0, out);  // block transfer
  EXPECT_TRUE(r.mine);
  ASSERT_EQ(r.replies, 1u);
  EXPECT_EQ(co::decode_sdo_response(out[0].payload())->abort_code, co::kAbortCommandSpecifier);
  EXPECT_EQ(rig.sim.handle(Frame::classic(0x605, std::array<std::uint8_t, 3>{}), 0, out).replies, 0u);
  const auto short_rpdo = rig.sim.handle(Frame::classic(0x205, std::array<std::uint8_t, 2>{0x0F, 0}), 0, out);
  ASSERT_EQ(short_rpdo.replies, 1u);  // EMCY "PDO length error"
  EXPECT_EQ(co::decode_emcy(out[0])->error_code, servoloop::sim::kEmcyPdoLength);
  EXPECT_EQ(rig.sim.counters().malformed, before.malformed + 3);
}

TEST(SimulatedCia402Lockstep, CyclesAllocateNothingOnEitherSide) {
  Rig rig;
  Cia402Drive d{host(c402::Mode::kCyclicSyncPosition)};
  rig.configure(d);
  ASSERT_TRUE(rig.enable(d));
  const JointCommand cmd{0.5, 0, 0, 0, 0};
  rig.cycle(d, &cmd);
  servoloop::test::AllocationGuard g;
  for (int i = 0; i < 100; ++i) rig.cycle(d, &cmd);
  EXPECT_EQ(g.count(), 0u);
  EXPECT_GE(d.feedback_count(), 200u);
}

TEST(SimulatedCia402Factory, BuildsFromAMotorSpecAndRejectsBadKeys) {
  // Built by hand: servoloop-sim's parser learns protocol=cia402 when the lead registers the factory.
  servoloop::sim::MotorSpec spec;
  spec.text = "protocol=cia402,id=7,gear=6,increments=4096,heartbeat_ms=20,kp=30";
  spec.protocol = "cia402";
  spec.node_id = 7;
  spec.motor = frictionless();
  spec.motor.gear_ratio = 6;
  spec.options = {{"increments", "4096"}, {"heartbeat_ms", "20"}, {"kp", "30"}};
  auto drive = servoloop::sim::make_simulated_cia402(spec);
  ASSERT_NE(drive, nullptr);
  EXPECT_EQ(drive->protocol(), "cia402");
  EXPECT_EQ(drive->node_id(), 7u);
  auto* cia = dynamic_cast<SimulatedCia402Drive*>(drive.get());
  ASSERT_NE(cia, nullptr);
  EXPECT_EQ(cia->object(0x608F, 1), 4096u);
  EXPECT_EQ(cia->object(0x6091, 1), 6u);
  EXPECT_EQ(cia->object(0x6091, 2), 1u);
  EXPECT_EQ(cia->object(0x1017, 0), 20u);
  EXPECT_DOUBLE_EQ(cia->scaling().gear_ratio, 6.0);
  const auto with = [&](std::uint32_t id, std::string model, std::pair<std::string, std::string> option) {
    servoloop::sim::MotorSpec s = spec;
    s.node_id = id;
    s.model = std::move(model);
    s.options = {std::move(option)};
    return s;
  };
  for (const auto& bad : {with(7, "", {"bogus", "1"}), with(200, "", {"kp", "1"}), with(7, "", {"max_torque", "-1"}),
                          with(7, "AK80-6", {"kp", "1"})}) {
    try {
      servoloop::sim::make_simulated_cia402(bad);
      ADD_FAILURE() << "accepted";
    } catch (const ConfigError& e) {
      EXPECT_NE(std::string(e.what()).find("accepted"), std::string::npos) << e.what();
    }
  }
}

TEST(SimulatedCia402Lockstep, SeededRandomFramesNeverCrashEitherSide) {
  // A long seeded random run over every COB-ID both sides listen on (run it under ASan/UBSan too).
  Rig rig;
  Cia402Drive d{host(c402::Mode::kCyclicSyncPosition)};
  rig.configure(d);
  std::mt19937 rng(402);
  const std::uint32_t ids[] = {0x000, 0x080, 0x085, 0x185, 0x205, 0x285, 0x305, 0x585, 0x605, 0x705};
  std::array<Frame, 8> out{};
  std::size_t replies = 0;
  for (int i = 0; i < 200'000; ++i) {
    Frame f;
    f.id = ids[rng() % std::size(ids)];
    f.len = static_cast<std::uint8_t>(rng() % 9);
    for (auto& b : f.data) b = static_cast<std::uint8_t>(rng());
    if (f.id == 0x000 && (rng() % 4) != 0) f.data[0] = 0x01;  // keep it mostly operational
    replies += rig.sim.handle(f, rig.now_ns, out).replies;
    d.handle(f);
    if (i % 64 == 0) rig.sim.step(1e-4, rig.now_ns += kSubstepNs, out);
  }
  EXPECT_GT(replies, 1000u);
  EXPECT_GT(rig.sim.counters().malformed + d.counters().malformed, 1000u);
  EXPECT_TRUE(std::isfinite(rig.sim.position_rad()));
}

// ---- the drive's control cascade (issue 15 item 5) -------------------------------------------------

namespace {

constexpr double kTwoPi = 2.0 * std::numbers::pi;

/// The plant servoloop-sim gives a protocol=cia402 motor by default, limited at 6072h (3 N m).
DcMotorParams default_plant() {
  DcMotorParams m = servoloop::sim::parse_motor_spec("protocol=cia402,id=5").motor;
  m.torque_limit = 3.0;
  return m;
}

/// 606Ch velocity actual value [increments/s], averaged over `cycles` control cycles of cmd.
double mean_velocity_actual(Rig& rig, Cia402Drive& d, const JointCommand& cmd, int cycles) {
  double sum = 0.0;
  for (int i = 0; i < cycles; ++i) {
    rig.cycle(d, &cmd);
    sum += static_cast<std::int32_t>(*rig.sim.object(c402::od::kVelocityActual, 0));
  }
  return sum / cycles;
}

/// A drive in CSV at `target_rev_s` [rev/s] for `settle_cycles` cycles; returns 606Ch's mean over 500 more.
double csv_steady_velocity(Rig& rig, double target_rev_s, int settle_cycles = 1000) {
  Cia402Drive d{host(c402::Mode::kCyclicSyncVelocity)};
  rig.configure(d);
  EXPECT_TRUE(rig.enable(d));
  const JointCommand cmd{0, target_rev_s * kTwoPi, 0, 0, 0};
  for (int i = 0; i < settle_cycles; ++i) rig.cycle(d, &cmd);
  return mean_velocity_actual(rig, d, cmd, 500);
}

}  // namespace

TEST(SimulatedCia402Cascade, CsvHoldsOneRevPerSecondWithoutSteadyStateError) {
  // Proportional-only, the default plant's friction held it at 58,630 increments/s.
  Rig rig(sim_params(), default_plant());
  EXPECT_NEAR(csv_steady_velocity(rig, 1.0), 65536.0, 0.005 * 65536.0);
}

TEST(SimulatedCia402Cascade, CsvHoldsItsVelocityAgainstALoadTorque) {
  DcMotorParams loaded = default_plant();
  loaded.coulomb = 1.0;  // a constant 1 N m against the motion, a third of 6072h
  Rig rig(sim_params(), loaded);
  EXPECT_NEAR(csv_steady_velocity(rig, 1.0), 65536.0, 0.005 * 65536.0);
  EXPECT_NEAR(rig.sim.torque_nm(), 1.0 + loaded.viscous * kTwoPi, 0.02);  // the integral carries the load
}

TEST(SimulatedCia402Cascade, CspTracksAStepWithoutSteadyStateError) {
  Rig rig(sim_params(), default_plant());
  Cia402Drive d{host(c402::Mode::kCyclicSyncPosition)};
  rig.configure(d);
  ASSERT_TRUE(rig.enable(d));
  const JointCommand step{1.0, 0, 0, 0, 0};
  for (int i = 0; i < 1500; ++i) rig.cycle(d, &step);
  // Against 0.05 N m of stiction a proportional cascade would stop 5 mrad short (c / (kv pos_gain)).
  const double increment_rad = kTwoPi / 65536.0;
  EXPECT_NEAR(rig.sim.position_rad(), 1.0, 2 * increment_rad);
  EXPECT_NEAR(d.state().position_rad, 1.0, 2 * increment_rad);
}

TEST(SimulatedCia402Cascade, CspTracksARampWithTheVelocityOffsetWithoutSteadyStateError) {
  Rig rig(sim_params(), default_plant());
  auto p = host(c402::Mode::kCyclicSyncPosition);
  p.rpdos = servoloop::drivers::default_rpdos(c402::Mode::kCyclicSyncPosition);
  co::PdoConfig feedforward;  // RPDO2: 60B1h, the host's velocity feedforward
  feedforward.number = 2;
  feedforward.mapping.add({c402::od::kVelocityOffset, 0, 32});
  p.rpdos.push_back(feedforward);
  Cia402Drive d{p};
  rig.configure(d);
  ASSERT_TRUE(rig.enable(d));
  constexpr double kRate = 1.0;  // [rad/s]
  double lag_sum = 0.0;
  double target = 0.0;
  constexpr int kCycles = 2000;
  for (int i = 0; i < kCycles; ++i) {
    target = kRate * 1e-9 * static_cast<double>(rig.now_ns);
    const JointCommand ramp{target, kRate, 0, 0, 0};
    rig.cycle(d, &ramp);
    if (i >= kCycles - 500) lag_sum += target - rig.sim.position_rad();
  }
  // Each target holds for one SYNC period while the joint moves on at the ramp's rate: the mean
  // lag behind the target of the last SYNC is minus half a period's travel, and no more.
  const double mean_lag = lag_sum / 500.0;
  EXPECT_NEAR(mean_lag, -0.5 * kRate * 1e-3, 0.2 * kRate * 1e-3);
  EXPECT_NEAR(rig.sim.velocity_rad_s(), kRate, 0.01 * kRate);
}

TEST(SimulatedCia402Cascade, TheIntegralDoesNotWindUpAtTheTorqueLimit) {
  auto sp = sim_params();
  sp.max_torque_per_mille = 500;  // 0.5 N m: the default plant tops out at (0.5 - 0.05) / 0.05 = 9 rad/s
  DcMotorParams plant = default_plant();
  plant.torque_limit = 0.5;
  Rig rig(sp, plant);
  Cia402Drive d{host(c402::Mode::kCyclicSyncVelocity)};
  rig.configure(d);
  ASSERT_TRUE(rig.enable(d));
  const JointCommand out_of_reach{0, 5.0 * kTwoPi, 0, 0, 0};
  for (int i = 0; i < 2000; ++i) rig.cycle(d, &out_of_reach);
  EXPECT_NEAR(rig.sim.velocity_rad_s(), 9.0, 0.05);
  EXPECT_NEAR(rig.sim.torque_nm(), 0.5, 1e-3);
  // Two seconds at the limit leave no wound-up integral: a reachable command is held within
  // 0.3 s (a wound-up one would stay at the limit for seconds).
  const JointCommand reachable{0, kTwoPi, 0, 0, 0};
  for (int i = 0; i < 300; ++i) rig.cycle(d, &reachable);
  EXPECT_NEAR(mean_velocity_actual(rig, d, reachable, 100), 65536.0, 0.005 * 65536.0);
}

TEST(SimulatedCia402Factory, FormerCspKeysSetTheCascadesProportionalPart) {
  auto spec = servoloop::sim::parse_motor_spec("protocol=cia402,id=7,kp=30,kd=2,tn_ms=25");
  auto drive = servoloop::sim::make_simulated_cia402(spec);
  const auto& p = dynamic_cast<SimulatedCia402Drive&>(*drive).params();
  EXPECT_DOUBLE_EQ(p.kv_nm_s_per_rad, 2.0);
  EXPECT_DOUBLE_EQ(p.position_gain_per_s, 15.0);  // kp = kv * pos_gain
  EXPECT_DOUBLE_EQ(p.velocity_integral_time_s, 0.025);
  const auto plain = servoloop::sim::make_simulated_cia402(servoloop::sim::parse_motor_spec("protocol=cia402,id=7"));
  const auto& defaults = dynamic_cast<SimulatedCia402Drive&>(*plain).params();
  EXPECT_DOUBLE_EQ(defaults.position_gain_per_s, 20.0);
  EXPECT_DOUBLE_EQ(defaults.kv_nm_s_per_rad, 0.5);
  EXPECT_DOUBLE_EQ(defaults.velocity_integral_time_s, 0.04);
  for (const char* both : {"protocol=cia402,id=7,kv=1,kd=1", "protocol=cia402,id=7,kp=10,pos_gain=10",
                           "protocol=cia402,id=7,kv=0,kp=10"}) {
    try {
      (void)servoloop::sim::make_simulated_cia402(servoloop::sim::parse_motor_spec(both));
      ADD_FAILURE() << "accepted " << both;
    } catch (const ConfigError& e) {
      EXPECT_NE(std::string(e.what()).find("accepted"), std::string::npos) << e.what();
    }
  }
}
