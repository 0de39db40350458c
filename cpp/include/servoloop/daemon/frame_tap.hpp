#pragma once
// The frames the loop sends and receives, for socket clients that subscribe with "frames": true
// (`servoloop record --can`). Each of the daemon's buses is wrapped in a TappedBus that copies
// every frame it carries into one shared lock-free ring while a subscriber wants them; the
// socket thread drains the ring. Off, a tapped send or receive costs one relaxed atomic load.
// Frames carry CLOCK_MONOTONIC times, the clock of the telemetry records' t_ns.
#include <atomic>
#include <cstdint>
#include <memory>

#include "servoloop/can/bus.hpp"
#include "servoloop/core/spsc_ring.hpp"

namespace servoloop::daemon {

/// One frame as a bus carried it.
struct TappedFrame {
  std::int64_t t_ns = 0;   ///< when the loop sent it or took it from the bus [ns, CLOCK_MONOTONIC]
  std::uint8_t bus = 0;    ///< index of its bus in the config's [buses] order
  bool received = false;   ///< true: read from the bus; false: sent by the daemon
  can::Frame frame;
};

/// The ring every TappedBus of one daemon writes into, and the switch that turns taps on.
class FrameTap {
 public:
  /// capacity: frames buffered between two drains (rounded up to 2^n).
  explicit FrameTap(std::size_t capacity = 16384) : ring_(capacity) {}

  /// Copy frames from now on (true) or not (false). Any thread.
  void enable(bool on) noexcept { enabled_.store(on, std::memory_order_relaxed); }
  bool enabled() const noexcept { return enabled_.load(std::memory_order_relaxed); }

  /// Copy one frame into the ring if the tap is on (any thread, wait-free, async-signal-safe).
  /// The ring has one producer at a time: a sender that finds another mid-push (the stall path,
  /// a crash handler) drops its copy and counts it, rather than wait.
  void record(std::uint8_t bus, bool received, const can::Frame& frame, std::int64_t t_ns) noexcept;

  /// Consumer side (one thread): the oldest frame, if any.
  bool pop(TappedFrame& out) noexcept { return ring_.pop(out); }

  /// Frames lost because the ring was full or another sender was mid-push.
  std::uint64_t dropped() const noexcept {
    return ring_.dropped() + contended_.load(std::memory_order_relaxed);
  }

 private:
  SpscRing<TappedFrame> ring_;
  std::atomic<bool> enabled_{false};
  std::atomic<bool> pushing_{false};
  std::atomic<std::uint64_t> contended_{0};
};

/// A Bus that forwards to another and shows the tap every frame sent (accepted by the bus) and
/// received. Everything else is the inner bus's.
class TappedBus final : public can::Bus {
 public:
  TappedBus(std::unique_ptr<can::Bus> inner, FrameTap& tap, std::uint8_t index)
      : inner_(std::move(inner)), tap_(tap), index_(index) {}

  can::SendStatus send(const can::Frame& frame) noexcept override;
  std::size_t send_batch(std::span<const can::Frame> frames) noexcept override;
  std::size_t receive(std::span<can::Frame> out) noexcept override;
  bool wait_readable(std::int64_t timeout_ns) noexcept override { return inner_->wait_readable(timeout_ns); }
  can::BusCounters counters() const noexcept override { return inner_->counters(); }
  int last_error() const noexcept override { return inner_->last_error(); }
  can::BusHealth health() const noexcept override { return inner_->health(); }
  bool needs_reopen() const noexcept override { return inner_->needs_reopen(); }
  void reopen() override { inner_->reopen(); }

  /// The wrapped bus.
  can::Bus& inner() noexcept { return *inner_; }
  const can::Bus& inner() const noexcept { return *inner_; }

 private:
  std::unique_ptr<can::Bus> inner_;
  FrameTap& tap_;
  std::uint8_t index_;
};

}  // namespace servoloop::daemon
