// Our CANopen master on real SocketCAN against an independent slave: tests/vcan/test_cia402_local_node.py
// starts the Python canopen library's LocalNode (with a little CiA 402 glue) on a vcan interface
// and runs this test with SERVOLOOP_CIA402_PEER=IFACE:NODE:MODE. Skipped otherwise.
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <cstdlib>
#include <string>

#include "servoloop/can/socketcan_bus.hpp"
#include "servoloop/core/time.hpp"
#include "servoloop/drivers/canopen_sdo_client.hpp"
#include "servoloop/drivers/cia402_drive.hpp"

namespace co = servoloop::drivers::canopen;
namespace c402 = servoloop::drivers::cia402;
using servoloop::can::Frame;
using servoloop::drivers::Cia402Drive;
using servoloop::drivers::Cia402DriveParams;
using servoloop::JointCommand;

namespace {

constexpr std::int64_t kPeriodNs = 5'000'000;  // generous: syscalls are slow in the UML guest

struct Peer {
  std::string iface;
  std::uint8_t node = 0;
  c402::Mode mode = c402::Mode::kCyclicSyncPosition;
};

bool peer_from_env(Peer& p) {
  const char* env = std::getenv("SERVOLOOP_CIA402_PEER");
  if (env == nullptr) return false;
  const std::string s(env);
  const auto a = s.find(':');
  const auto b = s.find(':', a + 1);
  p.iface = s.substr(0, a);
  p.node = static_cast<std::uint8_t>(std::stoi(s.substr(a + 1, b - a - 1)));
  p.mode = c402::mode_from_name(s.substr(b + 1)).value_or(c402::Mode::kCyclicSyncPosition);
  return true;
}

/// One cycle on the real bus: feedback in, RPDOs + SYNC out, then sleep to the next deadline.
void cycle(servoloop::can::Bus& bus, Cia402Drive& d, const JointCommand* cmd, std::int64_t& deadline) {
  std::array<Frame, 32> rx{};
  std::size_t n = 0;
  while ((n = bus.receive(rx)) > 0) {
    for (std::size_t i = 0; i < n; ++i) d.handle(rx[i]);
  }
  std::array<Frame, 5> tx{};
  std::size_t k = cmd ? d.encode_command(*cmd, tx) : d.encode_enable(tx);
  co::encode_sync(tx[k++]);
  ASSERT_EQ(bus.send_batch(std::span<const Frame>(tx.data(), k)), k);
  deadline += kPeriodNs;
  servoloop::sleep_until_ns(deadline);
}

}  // namespace

TEST(Cia402SocketCan, MasterConfiguresAPeerSlaveAndBringsItToOperationEnabled) {
  Peer peer;
  if (!peer_from_env(peer)) GTEST_SKIP() << "run by tests/vcan/test_cia402_local_node.py (SERVOLOOP_CIA402_PEER unset)";
  servoloop::can::SocketCanBus bus(peer.iface);
  co::SdoClientParams sp;
  sp.timeout_ns = 500'000'000;
  sp.retries = 2;
  co::SdoClient sdo(bus, peer.node, sp);
  Cia402DriveParams p;
  p.node_id = peer.node;
  p.mode = peer.mode;
  p.heartbeat_ms = 100;
  p.scaling = servoloop::drivers::read_scaling(sdo);
  EXPECT_EQ(sdo.read<std::uint32_t>(0x1000, 0), c402::kDeviceTypeServo);
  Cia402Drive d{p};
  servoloop::drivers::setup_cia402_node(bus, sdo, d);

  std::int64_t deadline = servoloop::monotonic_ns();
  for (int i = 0; i < 400 && !d.ready(); ++i) cycle(bus, d, nullptr, deadline);
  ASSERT_TRUE(d.ready()) << "statusword 0x" << std::hex << d.statusword();

  // The glue's ideal drive reports the latched target as its actual value.
  const JointCommand cmd{0.75, 1.5, 0, 0, 0.2};
  for (int i = 0; i < 40; ++i) cycle(bus, d, &cmd, deadline);
  switch (peer.mode) {
    case c402::Mode::kCyclicSyncPosition: EXPECT_NEAR(d.state().position_rad, 0.75, 1e-3); break;
    case c402::Mode::kCyclicSyncVelocity: EXPECT_NEAR(d.state().velocity_rad_s, 1.5, 1e-3); break;
    case c402::Mode::kCyclicSyncTorque: EXPECT_NEAR(d.state().torque_nm, 0.2, 1e-2); break;
  }
  EXPECT_GT(d.feedback_count(), 40u);
  EXPECT_EQ(d.nmt_state(), co::NmtState::kOperational);  // from its heartbeat (100 ms)
  EXPECT_FALSE(d.heartbeat_expired(servoloop::realtime_ns()));  // SocketCAN stamps with CLOCK_REALTIME
  EXPECT_EQ(d.state().error_code, 0);
  // Leave it disabled, as the Python side checks.
  for (int i = 0; i < 40 && d.drive_state() != c402::State::kSwitchOnDisabled; ++i) {
    std::array<Frame, 2> tx{};
    std::size_t k = d.encode_disable(tx);
    co::encode_sync(tx[k++]);
    bus.send_batch(std::span<const Frame>(tx.data(), k));
    deadline += kPeriodNs;
    servoloop::sleep_until_ns(deadline);
    std::array<Frame, 32> rx{};
    for (std::size_t n = bus.receive(rx), i2 = 0; i2 < n; ++i2) d.handle(rx[i2]);
  }
  EXPECT_EQ(d.drive_state(), c402::State::kSwitchOnDisabled);
}
