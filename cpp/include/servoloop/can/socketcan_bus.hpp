#pragma once
// SocketCanBus: the Bus on a Linux SocketCAN interface (CAN_RAW socket). Everything that can
// fail loudly (socket, bind, options, filters, buffers) happens in the constructor, which throws
// CanError; send/receive afterwards are non-blocking, noexcept and allocation-free: frames move
// through buffers preallocated for batches of max_batch frames (recvmmsg/sendmmsg).
#include <atomic>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "servoloop/can/bus.hpp"
#include "servoloop/can/frame.hpp"

namespace servoloop::can {

/// How to open a SocketCanBus.
struct SocketCanOptions {
  bool fd = false;               ///< accept and send CAN FD frames (interface MTU must be 72)
  std::vector<Filter> filters{};  ///< kernel acceptance filters; empty = receive everything
  bool receive_own = false;      ///< also receive the frames this socket sent
  bool loopback = true;          ///< other sockets on this host see our frames (vcan peers)
  int rcvbuf_bytes = 0;          ///< SO_RCVBUF [bytes]; 0 = kernel default (capped by rmem_max)
  int sndbuf_bytes = 0;          ///< SO_SNDBUF [bytes]; 0 = kernel default (capped by wmem_max)
  bool timestamps = true;        ///< kernel receive timestamps into Frame::timestamp_ns
  std::size_t max_batch = 64;    ///< frames per recvmmsg/sendmmsg call (buffers sized for it)
};

namespace detail {
struct SocketBuffers;  // preallocated mmsghdr/iovec/cmsg/frame buffers (socketcan_bus.cpp)
}

/// A CAN_RAW socket bound to one interface. Move-only; closes the socket when destroyed.
/// One thread sends and receives; counters() and needs_reopen() may be read, and reopen()
/// called, from any one other thread (the observer). A socket replaced by a reopen is closed by
/// the observer, never under it. close(), moves and the destructor: no other thread may use it.
///
/// Error frames (every class: CAN_ERR_MASK) are decoded into health(); ENETDOWN/ENODEV/ENXIO
/// on a send or receive make the state kDown, which holds until reopen() has built a new socket.
class SocketCanBus final : public Bus {
 public:
  /// Open interface (e.g. "can0", "vcan0"). Throws CanError naming the interface and the fix.
  explicit SocketCanBus(std::string_view interface, SocketCanOptions options = {});
  ~SocketCanBus() override;
  SocketCanBus(SocketCanBus&& other) noexcept;
  SocketCanBus& operator=(SocketCanBus&& other) noexcept;
  SocketCanBus(const SocketCanBus&) = delete;
  SocketCanBus& operator=(const SocketCanBus&) = delete;

  SendStatus send(const Frame& frame) noexcept override;
  /// One sendmmsg per max_batch frames; stops at the first invalid frame or failed send.
  std::size_t send_batch(std::span<const Frame> frames) noexcept override;
  /// Drains up to out.size() frames with recvmmsg (max_batch per call); error frames (decoded
  /// into health()) and malformed frames are dropped and counted, so fewer may be returned
  /// than were read.
  std::size_t receive(std::span<Frame> out) noexcept override;
  /// poll() for a waiting frame; timeout_ns < 0 waits forever. False on timeout or signal.
  bool wait_readable(std::int64_t timeout_ns) noexcept override;
  /// Snapshot; rx_overflow also asks the kernel (one getsockopt): call it outside the loop.
  BusCounters counters() const noexcept override;
  int last_error() const noexcept override { return last_error_; }
  /// Error-frame state, error counters and totals (owner thread).
  BusHealth health() const noexcept override { return health_; }
  /// True while the bus is down and no reopened socket is waiting to take over (any thread).
  bool needs_reopen() const noexcept override;
  /// Build a new socket with the constructor's options (throws CanError like the constructor,
  /// and when the interface is not up); the owner adopts it at its next receive/send, closing
  /// the old one: state ok, reopen_count + 1. Any one thread; never on the real-time path.
  void reopen() override;

  /// Close the socket now (later sends return kError, receives return 0).
  void close() noexcept;
  /// True until close() or a move away.
  bool is_open() const noexcept { return fd_.load(std::memory_order_relaxed) >= 0; }
  /// Interface name given at construction.
  const std::string& interface() const noexcept { return interface_; }
  /// The socket's file descriptor, for poll/epoll loops (-1 when closed).
  int fd() const noexcept { return fd_.load(std::memory_order_relaxed); }
  /// True when opened with options.fd.
  bool is_fd() const noexcept { return fd_mode_; }

 private:
  using Counters = detail::AtomicBusCounters;
  /// True when frame may go on this bus.
  bool admits(const Frame& frame) const noexcept;
  /// Count a refused frame; returns kInvalid.
  SendStatus refuse_invalid() noexcept;
  SendStatus classify_send_error(int err) noexcept;
  /// Decode message i of the last recvmmsg into out; false when it was dropped.
  bool decode_received(std::size_t i, std::size_t nbytes, Frame& out) noexcept;
  /// Record an errno from a socket call: kDown when it says the adapter is gone.
  void note_socket_error(int err) noexcept;
  /// Switch to a socket reopen() left waiting, if any (owner thread).
  void adopt_reopened() noexcept;
  void set_health(const BusHealth& h) noexcept;
  /// The socket, on the owner thread (the only one that changes it).
  int owned_fd() const noexcept { return fd_.load(std::memory_order_relaxed); }
  /// Close a socket adopt_reopened() replaced (observer thread).
  void close_retired() const noexcept;

  std::atomic<int> fd_{-1};  // written by the owner; the observer reads it for counters()
  bool fd_mode_ = false;
  std::string interface_;
  SocketCanOptions options_;                // kept for reopen()
  BusHealth health_{};                      // owner thread
  std::atomic<BusState> shared_state_{BusState::kOk};  // health_.state for other threads
  std::atomic<int> pending_fd_{-1};         // a reopened socket waiting for the owner
  mutable std::atomic<int> retired_fd_{-1};  // the owner's previous socket, for the observer to close
  std::unique_ptr<detail::SocketBuffers> buffers_;  // heap: iovecs point into it across moves
  detail::AtomicBusCounters counters_;
  int last_error_ = 0;
};

}  // namespace servoloop::can
