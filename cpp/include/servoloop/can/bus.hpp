#pragma once
// The Bus interface the control loop talks to. SocketCanBus (Linux SocketCAN) and VirtualBus
// (in-process, for lockstep simulation) implement it. send/receive are non-blocking,
// noexcept and allocation-free: they are called on the real-time path.
#include <atomic>
#include <cstddef>
#include <cstdint>
#include <span>
#include <string_view>

#include "servoloop/can/frame.hpp"

namespace servoloop::can {

/// Outcome of a non-blocking send.
enum class SendStatus : std::uint8_t {
  kOk,          ///< queued for transmission
  kWouldBlock,  ///< transmit queue full (ENOBUFS/EAGAIN): nothing sent, try next cycle
  kInvalid,     ///< frame not valid for this bus (FD frame on a classic bus, bad id/length)
  kError,       ///< bus down or other socket error (see last_error())
};

/// Acceptance filter: a frame passes when it has the same id format (standard vs extended) and
/// (frame.id & mask) == (id & mask). Mask bits beyond the id width are ignored; data and RTR
/// frames both pass. A bus with no filters receives everything.
struct Filter {
  std::uint32_t id = 0;
  std::uint32_t mask = 0;
  bool extended = false;  ///< match extended (29-bit) frames; otherwise standard (11-bit)

  /// Mask limited to the id width (11 or 29 bits).
  constexpr std::uint32_t id_mask() const noexcept {
    return mask & (extended ? kMaxExtendedId : kMaxStandardId);
  }

  /// True when id fits the id width (a filter with a wider id can never match).
  constexpr bool is_valid() const noexcept {
    return id <= (extended ? kMaxExtendedId : kMaxStandardId);
  }

  /// True when frame passes this filter.
  constexpr bool matches(const Frame& frame) const noexcept {
    return frame.extended == extended && (frame.id & id_mask()) == (id & id_mask());
  }
};

/// True when frame passes at least one of filters, or filters is empty.
constexpr bool passes_filters(std::span<const Filter> filters, const Frame& frame) noexcept {
  if (filters.empty()) return true;
  for (const auto& f : filters) {
    if (f.matches(frame)) return true;
  }
  return false;
}

/// Counters a bus keeps for diagnostics (a snapshot; see detail::AtomicBusCounters).
struct BusCounters {
  std::uint64_t tx_frames = 0;        ///< frames queued for transmission
  std::uint64_t rx_frames = 0;        ///< frames handed to receive()'s caller
  std::uint64_t tx_would_block = 0;   ///< sends refused because a queue was full
  std::uint64_t tx_invalid = 0;       ///< sends refused as invalid for this bus (kInvalid)
  std::uint64_t tx_errors = 0;        ///< sends failed with another error (kError)
  std::uint64_t rx_errors = 0;        ///< receive calls failed with a socket error
  std::uint64_t rx_invalid = 0;       ///< malformed frames received and dropped
  std::uint64_t rx_overflow = 0;      ///< frames lost because our receive queue was full
  std::uint64_t rx_error_frames = 0;  ///< CAN error frames received (decoded into health(), not returned)
};

/// Fault confinement state of the controller behind a bus, worst last, plus kDown for an
/// adapter that is gone (the socket reported ENETDOWN/ENODEV/ENXIO).
enum class BusState : std::uint8_t {
  kOk = 0,       ///< error active (or no error frame seen)
  kWarning = 1,  ///< an error counter reached the warning level (96)
  kPassive = 2,  ///< an error counter reached the passive level (128): the node may not flag errors
  kBusOff = 3,   ///< transmit errors above 255: the controller is off the bus until restarted
  kDown = 4,     ///< the interface is down or gone; only a reopen brings the bus back
};

/// Name of a state ("ok", "warning", "passive", "bus_off", "down").
std::string_view to_string(BusState s) noexcept;

/// A bus's health as its error frames and socket errors describe it. Small and trivially
/// copyable: the loop reads it every cycle and publishes it.
struct BusHealth {
  BusState state = BusState::kOk;
  std::uint32_t last_error_classes = 0;  ///< CAN_ERR_* class bits of the latest error frame (0: none yet)
  std::uint8_t last_controller = 0;      ///< its controller status byte (CAN_ERR_CRTL_* bits, data[1])
  std::uint8_t tx_error_count = 0;       ///< transmit error counter (TEC) last reported
  std::uint8_t rx_error_count = 0;       ///< receive error counter (REC) last reported
  std::uint64_t error_frames = 0;        ///< error frames decoded
  std::uint64_t bus_off_count = 0;       ///< entries into bus-off
  std::uint64_t restart_count = 0;       ///< controller restarts reported (CAN_ERR_RESTARTED)
  std::uint64_t controller_overflows = 0;  ///< controller rx/tx buffer overflows reported
  std::uint64_t reopen_count = 0;        ///< times the bus came back from kDown through a reopen
  int down_errno = 0;                    ///< errno that took the bus down (while kDown)
};

namespace detail {

/// BusCounters written by the one thread that owns the bus and readable from any other
/// (e.g. a telemetry thread) without a data race. Relaxed load+store instead of fetch_add:
/// there is a single writer, and a plain store costs nothing on the real-time path.
struct AtomicBusCounters {
  using Cell = std::atomic<std::uint64_t>;
  Cell tx_frames{0}, rx_frames{0}, tx_would_block{0}, tx_invalid{0}, tx_errors{0}, rx_errors{0},
      rx_invalid{0}, rx_overflow{0}, rx_error_frames{0};

  static void add(Cell& cell, std::uint64_t n = 1) noexcept {
    cell.store(cell.load(std::memory_order_relaxed) + n, std::memory_order_relaxed);
  }
  static void set(Cell& cell, std::uint64_t v) noexcept { cell.store(v, std::memory_order_relaxed); }

  BusCounters snapshot() const noexcept {
    constexpr auto r = std::memory_order_relaxed;
    return {tx_frames.load(r),  rx_frames.load(r),  tx_would_block.load(r),
            tx_invalid.load(r), tx_errors.load(r),  rx_errors.load(r),
            rx_invalid.load(r), rx_overflow.load(r), rx_error_frames.load(r)};
  }

  /// Overwrite every cell (used when a bus is moved).
  void assign(const BusCounters& c) noexcept {
    set(tx_frames, c.tx_frames);
    set(rx_frames, c.rx_frames);
    set(tx_would_block, c.tx_would_block);
    set(tx_invalid, c.tx_invalid);
    set(tx_errors, c.tx_errors);
    set(rx_errors, c.rx_errors);
    set(rx_invalid, c.rx_invalid);
    set(rx_overflow, c.rx_overflow);
    set(rx_error_frames, c.rx_error_frames);
  }
};

}  // namespace detail

class Bus {
 public:
  virtual ~Bus() = default;

  /// Queue one frame; never blocks.
  virtual SendStatus send(const Frame& frame) noexcept = 0;

  /// Queue frames in order; returns how many were queued before the first failure.
  virtual std::size_t send_batch(std::span<const Frame> frames) noexcept {
    std::size_t n = 0;
    for (const auto& f : frames) {
      if (send(f) != SendStatus::kOk) break;
      ++n;
    }
    return n;
  }

  /// Move up to out.size() received frames into out; returns the count (0 when none waiting).
  virtual std::size_t receive(std::span<Frame> out) noexcept = 0;

  /// Block up to timeout_ns [ns] until a frame is waiting (for non-RT threads). True if ready.
  virtual bool wait_readable(std::int64_t timeout_ns) noexcept = 0;

  /// Counters since the bus was opened.
  virtual BusCounters counters() const noexcept = 0;

  /// errno of the last failed operation (0 if none).
  virtual int last_error() const noexcept = 0;

  /// Health as error frames and socket errors report it; "ok" for a bus that has none.
  /// Owner thread (noexcept, allocation-free: read every cycle).
  virtual BusHealth health() const noexcept { return {}; }

  /// True when the bus is down and a reopen() is due (any thread).
  virtual bool needs_reopen() const noexcept { return false; }

  /// Re-create the bus after it went down (NOT on the real-time path; throws CanError when
  /// the interface is still missing or down). Called from one non-real-time thread while the
  /// owner keeps using the bus: the new socket takes over at the owner's next receive or send.
  virtual void reopen();
};

}  // namespace servoloop::can
