#pragma once
// FaultInjectionBus: a can::Bus decorator that makes any bus (a VirtualBus in lockstep, a
// SocketCanBus on vcan) misbehave the way real buses do and vcan never does by itself: a full
// transmit queue, error frames (bus-off, error passive, restarted), lost or corrupted frames, an
// adapter that disappears and comes back. Faults are scripted by the test between cycles; the
// random ones (drop/corrupt) come from a seeded generator, so lockstep runs stay reproducible.
// Every call is noexcept and allocation-free except reopen(), like the buses it stands for.
#include <cerrno>
#include <cstddef>
#include <cstdint>
#include <span>

#include "servoloop/can/bus.hpp"
#include "servoloop/can/frame.hpp"

namespace servoloop::sim {

/// What the decorator did so far.
struct FaultInjectionCounters {
  std::uint64_t refused_calls = 0;    ///< send/send_batch calls refused by the script
  std::uint64_t refused_frames = 0;   ///< frames those calls did not send
  std::uint64_t injected_errors = 0;  ///< error frames decoded into health()
  std::uint64_t dropped = 0;          ///< received frames dropped
  std::uint64_t corrupted = 0;        ///< received frames corrupted (one bit flipped or length changed)
  std::uint64_t lost_while_down = 0;  ///< frames the inner bus received while we were down (discarded)
};

class FaultInjectionBus final : public can::Bus {
 public:
  /// Error frames that can wait for the next receive().
  static constexpr std::size_t kMaxPendingErrors = 16;

  /// Decorate inner (not owned; outlives this). seed drives the drop/corrupt decisions.
  explicit FaultInjectionBus(can::Bus& inner, std::uint64_t seed = 1) noexcept;

  // --- the script (owner thread) -------------------------------------------------------------
  /// The next `calls` send()/send_batch() calls are refused: kWouldBlock / 0 frames, errno
  /// ENOBUFS, tx_would_block counted, nothing reaches the inner bus. The loop makes one
  /// send_batch per bus per cycle, so this is a window of `calls` cycles there.
  void refuse_sends(std::uint64_t calls) noexcept;
  /// Deliver error_frame (Frame::error set, e.g. can::make_error_frame) at the next receive(),
  /// decoded into health() as SocketCanBus does. False when kMaxPendingErrors already wait.
  bool inject_error(const can::Frame& error_frame) noexcept;
  /// The controller went bus-off (CAN_ERR_BUSOFF).
  bool inject_bus_off() noexcept;
  /// The controller went error passive on transmit, TEC 128 (CAN_ERR_CRTL, CAN_ERR_CRTL_TX_PASSIVE).
  bool inject_error_passive() noexcept;
  /// The controller restarted after bus-off (CAN_ERR_RESTARTED).
  bool inject_restarted() noexcept;
  /// From now on each received frame is dropped with probability drop, else corrupted with
  /// probability corrupt (values clamped to 0..1; 0, 0 turns it off).
  void set_receive_faults(double drop, double corrupt) noexcept;
  /// The adapter disappears: sends return kError (errno err), receives return 0 and discard what
  /// the inner bus got, health() is kDown, needs_reopen() is true, reopen() throws.
  void go_down(int err = ENETDOWN) noexcept;
  /// The adapter is back: the next reopen() succeeds; the bus stays down until then.
  void come_back() noexcept;

  // --- can::Bus ------------------------------------------------------------------------------
  can::SendStatus send(const can::Frame& frame) noexcept override;
  std::size_t send_batch(std::span<const can::Frame> frames) noexcept override;
  std::size_t receive(std::span<can::Frame> out) noexcept override;
  bool wait_readable(std::int64_t timeout_ns) noexcept override;
  /// The inner bus's counters plus what was injected (refusals, error frames, send errors).
  can::BusCounters counters() const noexcept override;
  int last_error() const noexcept override;
  /// The injected health, or the inner bus's when that is worse.
  can::BusHealth health() const noexcept override;
  bool needs_reopen() const noexcept override;
  /// Throws CanError while the adapter is gone; else the bus comes back (state ok,
  /// reopen_count + 1) at the next receive/send, as SocketCanBus adopts a reopened socket.
  void reopen() override;

  const FaultInjectionCounters& injected() const noexcept { return injected_; }
  can::Bus& inner() noexcept { return inner_; }

 private:
  bool refuse_call(std::size_t frames) noexcept;
  void adopt_reopen() noexcept;
  void apply_pending_errors() noexcept;
  bool mangle(can::Frame& frame) noexcept;  // false: drop it
  std::uint64_t next_random() noexcept;
  double uniform() noexcept;  // [0, 1)

  can::Bus& inner_;
  std::uint64_t rng_;
  std::uint64_t refuse_left_ = 0;
  can::Frame pending_[kMaxPendingErrors]{};
  std::size_t pending_count_ = 0;
  double drop_ = 0.0, corrupt_ = 0.0;
  bool down_ = false, gone_ = false, reopen_due_ = false;
  int last_error_ = 0;
  can::BusHealth health_{};
  std::uint64_t tx_errors_ = 0;
  FaultInjectionCounters injected_{};
};

}  // namespace servoloop::sim
