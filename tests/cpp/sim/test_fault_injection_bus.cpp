// FaultInjectionBus over a VirtualBus: each scripted fault does what it says, and only that.
#include <gtest/gtest.h>

#include <array>
#include <cerrno>
#include <vector>

#include "alloc_counter.hpp"
#include "servoloop/can/error_frame.hpp"
#include "servoloop/can/virtual_bus.hpp"
#include "servoloop/core/error.hpp"
#include "servoloop/sim/fault_injection_bus.hpp"

using namespace servoloop;

namespace {

const std::array<std::uint8_t, 8> kBytes{1, 2, 3, 4, 5, 6, 7, 8};

struct Pair {
  can::VirtualBusHub hub{512};
  can::VirtualBus inner{hub}, peer{hub};
  sim::FaultInjectionBus bus{inner, 42};

  std::vector<can::Frame> receive_all() {
    std::vector<can::Frame> out(512);
    out.resize(bus.receive(out));
    return out;
  }
};

TEST(FaultInjectionBus, PassesEverythingThroughWhenNoFaultIsScripted) {
  Pair p;
  const can::Frame f = can::Frame::classic(0x123, kBytes);
  ASSERT_EQ(p.bus.send(f), can::SendStatus::kOk);
  std::array<can::Frame, 4> got{};
  ASSERT_EQ(p.peer.receive(got), 1u);
  EXPECT_EQ(got[0], f);
  ASSERT_EQ(p.peer.send(f), can::SendStatus::kOk);
  EXPECT_EQ(p.receive_all(), std::vector<can::Frame>{f});
  EXPECT_EQ(p.bus.health().state, can::BusState::kOk);
  EXPECT_EQ(p.bus.counters().tx_frames, 1u);
}

TEST(FaultInjectionBus, RefusesExactlyTheScriptedNumberOfCalls) {
  Pair p;
  const std::array<can::Frame, 2> batch{can::Frame::classic(1, kBytes), can::Frame::classic(2, kBytes)};
  p.bus.refuse_sends(2);
  EXPECT_EQ(p.bus.send(batch[0]), can::SendStatus::kWouldBlock);
  EXPECT_EQ(p.bus.last_error(), ENOBUFS);
  EXPECT_EQ(p.bus.send_batch(batch), 0u);
  EXPECT_EQ(p.bus.send_batch(batch), 2u);
  EXPECT_EQ(p.peer.pending(), 2u) << "refused frames never reach the bus later";
  EXPECT_EQ(p.bus.injected().refused_calls, 2u);
  EXPECT_EQ(p.bus.injected().refused_frames, 3u);
  EXPECT_EQ(p.bus.counters().tx_would_block, 2u);
}

TEST(FaultInjectionBus, InjectedErrorFramesChangeHealthAndAreNotReceived) {
  Pair p;
  ASSERT_TRUE(p.bus.inject_error_passive());
  EXPECT_EQ(p.bus.health().state, can::BusState::kOk) << "applied at the next receive";
  EXPECT_TRUE(p.receive_all().empty());
  EXPECT_EQ(p.bus.health().state, can::BusState::kPassive);
  ASSERT_TRUE(p.bus.inject_bus_off());
  p.receive_all();
  EXPECT_EQ(p.bus.health().state, can::BusState::kBusOff);
  ASSERT_TRUE(p.bus.inject_restarted());
  p.receive_all();
  EXPECT_EQ(p.bus.health().state, can::BusState::kOk);
  EXPECT_EQ(p.bus.health().restart_count, 1u);
  EXPECT_EQ(p.bus.counters().rx_error_frames, 3u);
  for (std::size_t i = 0; i < sim::FaultInjectionBus::kMaxPendingErrors; ++i) ASSERT_TRUE(p.bus.inject_bus_off());
  EXPECT_FALSE(p.bus.inject_bus_off()) << "the pending queue is bounded";
}

TEST(FaultInjectionBus, DropAndCorruptAreSeededAndCounted) {
  auto run = [](std::uint64_t seed) {
    can::VirtualBusHub hub(512);
    can::VirtualBus inner(hub), peer(hub);
    sim::FaultInjectionBus bus(inner, seed);
    bus.set_receive_faults(0.25, 0.5);
    const can::Frame f = can::Frame::classic(0x10, kBytes);
    for (int i = 0; i < 400; ++i) EXPECT_EQ(peer.send(f), can::SendStatus::kOk);
    std::vector<can::Frame> out(512);
    out.resize(bus.receive(out));
    std::size_t changed = 0;
    for (const auto& g : out) {
      EXPECT_EQ(g.id, 0x10u) << "corruption keeps the id";
      changed += g == f ? 0 : 1;
    }
    EXPECT_EQ(out.size() + bus.injected().dropped, 400u);
    EXPECT_EQ(changed, bus.injected().corrupted) << "every corruption changes the frame";
    return std::pair{out, bus.injected().dropped};
  };
  const auto a = run(3), b = run(3), c = run(4);
  EXPECT_EQ(a, b);
  EXPECT_NE(a, c);
  EXPECT_GT(a.second, 60u);   // ~100 of 400 expected at p = 0.25
  EXPECT_LT(a.second, 140u);
}

TEST(FaultInjectionBus, GoneAdapterIsDownUntilItComesBackAndIsReopened) {
  Pair p;
  const can::Frame f = can::Frame::classic(0x10, kBytes);
  p.bus.go_down(ENODEV);
  EXPECT_EQ(p.bus.send(f), can::SendStatus::kError);
  EXPECT_EQ(p.bus.last_error(), ENODEV);
  EXPECT_EQ(p.bus.health().state, can::BusState::kDown);
  EXPECT_TRUE(p.bus.needs_reopen());
  ASSERT_EQ(p.peer.send(f), can::SendStatus::kOk);
  EXPECT_TRUE(p.receive_all().empty());
  EXPECT_EQ(p.bus.injected().lost_while_down, 1u);
  EXPECT_THROW(p.bus.reopen(), CanError);
  p.bus.come_back();
  EXPECT_EQ(p.bus.health().state, can::BusState::kDown) << "back, but not reopened";
  p.bus.reopen();
  EXPECT_FALSE(p.bus.needs_reopen());
  EXPECT_EQ(p.bus.send(f), can::SendStatus::kOk);
  EXPECT_EQ(p.bus.health().state, can::BusState::kOk);
  EXPECT_EQ(p.bus.health().reopen_count, 1u);
  EXPECT_EQ(p.bus.counters().tx_errors, 1u);
}

TEST(FaultInjectionBus, EveryCallIsAllocationFree) {
  Pair p;
  const can::Frame f = can::Frame::classic(0x10, kBytes);
  std::array<can::Frame, 8> out{};
  p.bus.set_receive_faults(0.3, 0.3);
  servoloop::test::AllocationGuard guard;
  for (int i = 0; i < 50; ++i) {
    p.bus.refuse_sends(i % 3 == 0 ? 1 : 0);
    p.bus.send(f);
    p.peer.send(f);
    p.bus.inject_bus_off();
    p.bus.inject_restarted();
    p.bus.receive(out);
    p.peer.receive(out);
    (void)p.bus.health();
    (void)p.bus.counters();
  }
  p.bus.go_down();
  p.bus.send(f);
  p.bus.receive(out);
  EXPECT_EQ(guard.count(), 0u);
}

}  // namespace
