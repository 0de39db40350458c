// VirtualBus: broadcast medium semantics, filters, FD handling, full queues, no allocations.
#include <gtest/gtest.h>

#include <array>
#include <cstdint>
#include <vector>

#include "alloc_counter.hpp"
#include "servoloop/can/virtual_bus.hpp"
#include "servoloop/core/error.hpp"

namespace servoloop::can {
namespace {

Frame std_frame(std::uint32_t id, std::uint8_t first_byte = 0) {
  const std::array<std::uint8_t, 2> bytes{first_byte, 0xAA};
  return Frame::classic(id, bytes);
}

Frame ext_frame(std::uint32_t id) {
  Frame f = std_frame(id);
  f.extended = true;
  return f;
}

std::vector<Frame> drain(VirtualBus& bus) {
  std::vector<Frame> out(64);
  out.resize(bus.receive(out));
  return out;
}

TEST(VirtualBus, BroadcastsToEveryOtherEndpoint) {
  VirtualBusHub hub(8);
  VirtualBus a(hub), b(hub), c(hub);
  EXPECT_EQ(hub.endpoint_count(), 3u);
  ASSERT_EQ(a.send(std_frame(0x10, 1)), SendStatus::kOk);
  ASSERT_EQ(b.send(std_frame(0x11, 2)), SendStatus::kOk);
  EXPECT_EQ(drain(a), std::vector<Frame>{std_frame(0x11, 2)});
  EXPECT_EQ(drain(b), std::vector<Frame>{std_frame(0x10, 1)});
  EXPECT_EQ(drain(c), (std::vector<Frame>{std_frame(0x10, 1), std_frame(0x11, 2)}));
  EXPECT_EQ(a.counters().tx_frames, 1u);
  EXPECT_EQ(c.counters().rx_frames, 2u);
  EXPECT_FALSE(c.wait_readable(1'000'000));
}

TEST(VirtualBus, ReceiveOwnIsOptIn) {
  VirtualBusHub hub;
  VirtualBus quiet(hub), echo(hub, {.receive_own = true});
  echo.send(std_frame(1));
  quiet.send(std_frame(2));
  EXPECT_EQ(drain(echo), (std::vector<Frame>{std_frame(1), std_frame(2)}));
  EXPECT_EQ(drain(quiet), std::vector<Frame>{std_frame(1)});
}

TEST(VirtualBus, FiltersKeepStandardAndExtendedApart) {
  VirtualBusHub hub;
  VirtualBus tx(hub);
  VirtualBus std_rx(hub, {.filters = {Filter{0x100, 0x7F0, false}}});
  VirtualBus ext_rx(hub, {.filters = {Filter{0x18DA00F1, 0x1FFFFF00, true}}});
  VirtualBus all_rx(hub);
  const std::vector<Frame> sent{std_frame(0x105), std_frame(0x205), ext_frame(0x105),
                                ext_frame(0x18DA00AB), ext_frame(0x18DB00AB)};
  for (const Frame& f : sent) ASSERT_EQ(tx.send(f), SendStatus::kOk);
  EXPECT_EQ(drain(std_rx), std::vector<Frame>{std_frame(0x105)});
  EXPECT_EQ(drain(ext_rx), std::vector<Frame>{ext_frame(0x18DA00AB)});
  EXPECT_EQ(drain(all_rx), sent);
}

TEST(VirtualBus, InvalidFilterIsAConfigurationError) {
  VirtualBusHub hub;
  EXPECT_THROW(VirtualBus(hub, {.filters = {Filter{0x800, 0x7FF, false}}}), CanError);
  EXPECT_THROW(VirtualBusHub(0), CanError);
}

TEST(VirtualBus, FdFramesNeedFdEndpoints) {
  VirtualBusHub hub;
  VirtualBus classic(hub), fd_a(hub, {.fd = true}), fd_b(hub, {.fd = true});
  const std::array<std::uint8_t, 64> bytes{1, 2, 3};
  const Frame fd_frame = Frame::canfd(0x321, bytes, false, true);
  EXPECT_EQ(classic.send(fd_frame), SendStatus::kInvalid);
  EXPECT_EQ(classic.counters().tx_invalid, 1u);
  EXPECT_EQ(classic.last_error(), EINVAL);
  EXPECT_EQ(fd_b.pending(), 0u) << "a refused frame reaches nobody";
  ASSERT_EQ(fd_a.send(fd_frame), SendStatus::kOk);
  EXPECT_EQ(drain(fd_b), std::vector<Frame>{fd_frame});
  EXPECT_EQ(classic.pending(), 0u) << "a classic endpoint does not see FD frames";
  ASSERT_EQ(fd_a.send(std_frame(7)), SendStatus::kOk) << "classic frames go everywhere";
  EXPECT_EQ(drain(classic), std::vector<Frame>{std_frame(7)});
  EXPECT_TRUE(fd_a.is_fd());
  EXPECT_FALSE(classic.is_fd());
}

TEST(VirtualBus, InvalidFramesAreRefused) {
  VirtualBusHub hub;
  VirtualBus a(hub), b(hub);
  Frame bad = std_frame(0x800);  // standard ids stop at 0x7FF
  EXPECT_EQ(a.send(bad), SendStatus::kInvalid);
  bad = std_frame(1);
  bad.len = 9;
  EXPECT_EQ(a.send(bad), SendStatus::kInvalid);
  EXPECT_EQ(a.counters().tx_invalid, 2u);
  EXPECT_EQ(b.pending(), 0u);
}

TEST(VirtualBus, FullQueueRefusesTheFrameForEveryone) {
  VirtualBusHub hub(4);
  VirtualBus tx(hub), slow(hub), fast(hub);
  for (std::uint8_t i = 0; i < 4; ++i) {
    ASSERT_EQ(tx.send(std_frame(0x20, i)), SendStatus::kOk);
    EXPECT_EQ(drain(fast).size(), 1u);
  }
  EXPECT_EQ(tx.send(std_frame(0x20, 99)), SendStatus::kWouldBlock);
  EXPECT_EQ(tx.send(std_frame(0x20, 99)), SendStatus::kWouldBlock);
  EXPECT_EQ(tx.last_error(), ENOBUFS);
  EXPECT_EQ(tx.counters().tx_would_block, 2u);
  EXPECT_EQ(tx.counters().tx_frames, 4u);
  EXPECT_EQ(slow.counters().rx_overflow, 2u);
  EXPECT_EQ(fast.counters().rx_overflow, 0u);
  EXPECT_EQ(fast.pending(), 0u) << "all or nothing: no duplicate when the sender retries";
  const auto got = drain(slow);
  ASSERT_EQ(got.size(), 4u);
  for (std::uint8_t i = 0; i < 4; ++i) EXPECT_EQ(got[i].data[0], i) << "FIFO order";
  EXPECT_EQ(tx.send(std_frame(0x20, 99)), SendStatus::kOk);
}

TEST(VirtualBus, RingWrapsAroundInOrder) {
  VirtualBusHub hub(5);
  VirtualBus tx(hub), rx(hub);
  std::array<Frame, 3> out{};
  std::uint8_t next_sent = 0, next_seen = 0;
  for (int round = 0; round < 20; ++round) {
    for (int k = 0; k < 3; ++k) ASSERT_EQ(tx.send(std_frame(1, next_sent++)), SendStatus::kOk);
    const std::size_t n = rx.receive(out);
    ASSERT_EQ(n, 3u);
    for (std::size_t i = 0; i < n; ++i) EXPECT_EQ(out[i].data[0], next_seen++);
  }
  EXPECT_EQ(rx.receive(std::span(out).first(0)), 0u);
}

TEST(VirtualBus, StampsTheHubTime) {
  VirtualBusHub hub;
  VirtualBus tx(hub), rx(hub);
  hub.set_time_ns(1'500'000);
  tx.send(std_frame(1));
  hub.set_time_ns(2'500'000);
  tx.send(std_frame(2));
  const auto got = drain(rx);
  ASSERT_EQ(got.size(), 2u);
  EXPECT_EQ(got[0].timestamp_ns, 1'500'000);
  EXPECT_EQ(got[1].timestamp_ns, 2'500'000);
  EXPECT_EQ(hub.time_ns(), 2'500'000);
}

TEST(VirtualBus, SendAndReceiveNeverAllocate) {
  VirtualBusHub hub(16);
  VirtualBus a(hub, {.fd = true}), b(hub, {.fd = true, .filters = {Filter{0x100, 0x700}}});
  std::array<Frame, 8> out{};
  const std::array<std::uint8_t, 64> bytes{};
  const std::array<Frame, 3> batch{std_frame(0x101), Frame::canfd(0x102, bytes, false, true),
                                   std_frame(0x201)};
  servoloop::test::AllocationGuard guard;
  std::size_t received = 0;
  for (int i = 0; i < 100; ++i) {
    a.send_batch(batch);
    a.send(std_frame(0x900));  // invalid: counted, refused
    received += b.receive(out);
    b.wait_readable(0);
    (void)a.counters();
  }
  EXPECT_EQ(guard.count(), 0u);
  EXPECT_EQ(received, 200u);
}

TEST(VirtualBus, DetachesAndOutlivesTheHub) {
  auto hub = std::make_unique<VirtualBusHub>();
  VirtualBus a(*hub);
  {
    VirtualBus gone(*hub);
    EXPECT_EQ(hub->endpoint_count(), 2u);
  }
  EXPECT_EQ(hub->endpoint_count(), 1u);
  VirtualBus b(*hub);
  hub.reset();  // endpoints keep the medium alive
  ASSERT_EQ(a.send(std_frame(3)), SendStatus::kOk);
  EXPECT_EQ(drain(b), std::vector<Frame>{std_frame(3)});
}

TEST(VirtualBus, MovedEndpointKeepsItsQueue) {
  VirtualBusHub hub;
  VirtualBus tx(hub), rx(hub);
  tx.send(std_frame(5));
  VirtualBus moved(std::move(rx));
  EXPECT_EQ(hub.endpoint_count(), 2u);
  EXPECT_EQ(drain(moved), std::vector<Frame>{std_frame(5)});
  EXPECT_EQ(rx.send(std_frame(6)), SendStatus::kError);  // NOLINT(bugprone-use-after-move)
  EXPECT_EQ(rx.pending(), 0u);
  tx = VirtualBus(hub);
  EXPECT_EQ(hub.endpoint_count(), 2u) << "move-assignment detached the old endpoint";
}

}  // namespace
}  // namespace servoloop::can
