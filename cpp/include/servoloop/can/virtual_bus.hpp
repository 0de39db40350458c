#pragma once
// VirtualBus: an in-process CAN bus for lockstep simulation. A VirtualBusHub is the medium;
// each VirtualBus is an endpoint attached to it with its own preallocated receive queue.
// A frame one endpoint sends is delivered to every other endpoint (and to itself with
// receive_own) whose filters and FD setting accept it, the way SocketCAN delivers to the
// sockets on one interface.
//
// Threads: a hub and its endpoints are used from ONE thread (the lockstep loop runs the
// controller and the simulated drives in turn), so there are no locks; counters() may be read
// from any thread. Attaching and destroying endpoints allocate; send/receive never do.
#include <cstddef>
#include <cstdint>
#include <memory>
#include <span>
#include <vector>

#include "servoloop/can/bus.hpp"
#include "servoloop/can/frame.hpp"

namespace servoloop::can {

/// How an endpoint attaches to a VirtualBusHub.
struct VirtualBusOptions {
  bool fd = false;              ///< send and receive CAN FD frames (else FD frames are not seen)
  std::vector<Filter> filters{};  ///< acceptance filters; empty = receive everything
  bool receive_own = false;     ///< also receive the frames this endpoint sent
};

namespace detail {
struct VirtualMedium;  // endpoints' queues and the simulated time (virtual_bus.cpp)
struct VirtualPort;
}  // namespace detail

/// The shared medium. Endpoints keep it alive, so it may be destroyed before them.
class VirtualBusHub {
 public:
  /// queue_capacity: frames each endpoint can hold before senders get kWouldBlock (>= 1).
  explicit VirtualBusHub(std::size_t queue_capacity = 256);
  VirtualBusHub(VirtualBusHub&&) noexcept = default;
  VirtualBusHub& operator=(VirtualBusHub&&) noexcept = default;
  VirtualBusHub(const VirtualBusHub&) = delete;
  VirtualBusHub& operator=(const VirtualBusHub&) = delete;
  ~VirtualBusHub();

  /// Receive-queue capacity of every endpoint [frames].
  std::size_t queue_capacity() const noexcept;
  /// Endpoints currently attached.
  std::size_t endpoint_count() const noexcept;
  /// Simulated time stamped into Frame::timestamp_ns of frames delivered from now on [ns].
  void set_time_ns(std::int64_t t_ns) noexcept;
  /// The simulated time set last [ns] (0 until set).
  std::int64_t time_ns() const noexcept;

 private:
  friend class VirtualBus;
  std::shared_ptr<detail::VirtualMedium> medium_;
};

/// One endpoint on a VirtualBusHub. Move-only; detaches when destroyed.
///
/// send() is all-or-nothing: when any receiver that would take the frame has a full queue,
/// nobody gets it, the sender gets kWouldBlock (tx_would_block) and each full receiver counts
/// rx_overflow, so a retry never duplicates a frame. Every endpoint must therefore be drained.
class VirtualBus final : public Bus {
 public:
  /// Attach a new endpoint to hub. Throws CanError for an invalid filter.
  explicit VirtualBus(VirtualBusHub& hub, VirtualBusOptions options = {});
  ~VirtualBus() override;
  VirtualBus(VirtualBus&& other) noexcept;
  VirtualBus& operator=(VirtualBus&& other) noexcept;
  VirtualBus(const VirtualBus&) = delete;
  VirtualBus& operator=(const VirtualBus&) = delete;

  SendStatus send(const Frame& frame) noexcept override;
  std::size_t receive(std::span<Frame> out) noexcept override;
  /// Never blocks: in lockstep nothing else can deliver while we wait. True if a frame waits.
  bool wait_readable(std::int64_t timeout_ns) noexcept override;
  BusCounters counters() const noexcept override;
  int last_error() const noexcept override;

  /// Frames waiting in this endpoint's queue.
  std::size_t pending() const noexcept;
  /// True when opened with options.fd.
  bool is_fd() const noexcept;

 private:
  void detach() noexcept;

  std::shared_ptr<detail::VirtualMedium> medium_;
  detail::VirtualPort* port_ = nullptr;  // owned by medium_; null after a move away
};

}  // namespace servoloop::can
