#include "servoloop/can/virtual_bus.hpp"

#include <algorithm>
#include <cerrno>
#include <string>
#include <utility>

#include "can/filter_check.hpp"
#include "servoloop/core/error.hpp"

namespace servoloop::can {

namespace detail {

/// One endpoint's receive queue (a ring of fixed capacity) and its bookkeeping.
struct VirtualPort {
  VirtualBusOptions options;
  std::vector<Frame> ring;
  std::size_t head = 0;   // oldest waiting frame
  std::size_t count = 0;  // frames waiting
  AtomicBusCounters counters;
  int last_error = 0;

  VirtualPort(VirtualBusOptions o, std::size_t capacity) : options(std::move(o)), ring(capacity) {}

  bool accepts(const Frame& f) const noexcept {
    return (!f.fd || options.fd) && passes_filters(options.filters, f);
  }
  bool full() const noexcept { return count == ring.size(); }

  void push(const Frame& f, std::int64_t t_ns) noexcept {
    Frame& slot = ring[(head + count) % ring.size()];
    slot = f;
    slot.timestamp_ns = t_ns;
    ++count;
  }

  std::size_t pop(std::span<Frame> out) noexcept {
    const std::size_t n = std::min(out.size(), count);
    for (std::size_t i = 0; i < n; ++i) {
      out[i] = ring[head];
      head = (head + 1) % ring.size();
    }
    count -= n;
    return n;
  }
};

struct VirtualMedium {
  std::size_t capacity;
  std::int64_t time_ns = 0;
  std::vector<std::unique_ptr<VirtualPort>> ports;  // in attach order = delivery order

  explicit VirtualMedium(std::size_t c) : capacity(c) {}

  /// True when port should get a frame that sender sent.
  static bool delivers(const VirtualPort& port, const VirtualPort& sender, const Frame& f) noexcept {
    return (&port != &sender || sender.options.receive_own) && port.accepts(f);
  }

  /// Deliver f to every port that takes it, or to none when one of them is full.
  bool broadcast(const VirtualPort& sender, const Frame& f) noexcept {
    bool room = true;
    for (const auto& p : ports) {
      if (delivers(*p, sender, f) && p->full()) {
        AtomicBusCounters::add(p->counters.rx_overflow);
        room = false;
      }
    }
    if (!room) return false;
    for (const auto& p : ports) {
      if (delivers(*p, sender, f)) p->push(f, time_ns);
    }
    return true;
  }
};

}  // namespace detail

using Counters = detail::AtomicBusCounters;

VirtualBusHub::VirtualBusHub(std::size_t queue_capacity) {
  if (queue_capacity == 0) throw CanError("VirtualBusHub: queue_capacity must be at least 1 frame");
  medium_ = std::make_shared<detail::VirtualMedium>(queue_capacity);
}

VirtualBusHub::~VirtualBusHub() = default;

std::size_t VirtualBusHub::queue_capacity() const noexcept { return medium_ ? medium_->capacity : 0; }
std::size_t VirtualBusHub::endpoint_count() const noexcept { return medium_ ? medium_->ports.size() : 0; }
void VirtualBusHub::set_time_ns(std::int64_t t_ns) noexcept {
  if (medium_) medium_->time_ns = t_ns;
}
std::int64_t VirtualBusHub::time_ns() const noexcept { return medium_ ? medium_->time_ns : 0; }

VirtualBus::VirtualBus(VirtualBusHub& hub, VirtualBusOptions options) : medium_(hub.medium_) {
  if (!medium_) throw CanError("VirtualBus: the hub was moved away");
  detail::check_filters(options.filters, "a VirtualBus endpoint");
  auto port = std::make_unique<detail::VirtualPort>(std::move(options), medium_->capacity);
  port_ = port.get();
  medium_->ports.push_back(std::move(port));
}

VirtualBus::~VirtualBus() { detach(); }

VirtualBus::VirtualBus(VirtualBus&& other) noexcept
    : medium_(std::move(other.medium_)), port_(std::exchange(other.port_, nullptr)) {}

VirtualBus& VirtualBus::operator=(VirtualBus&& other) noexcept {
  if (this != &other) {
    detach();
    medium_ = std::move(other.medium_);
    port_ = std::exchange(other.port_, nullptr);
  }
  return *this;
}

void VirtualBus::detach() noexcept {
  if (!medium_ || !port_) return;
  auto& ports = medium_->ports;
  std::erase_if(ports, [this](const auto& p) { return p.get() == port_; });
  port_ = nullptr;
  medium_.reset();
}

SendStatus VirtualBus::send(const Frame& frame) noexcept {
  if (!port_) return SendStatus::kError;
  if (!frame.is_valid() || (frame.fd && !port_->options.fd)) {
    port_->last_error = EINVAL;
    Counters::add(port_->counters.tx_invalid);
    return SendStatus::kInvalid;
  }
  if (!medium_->broadcast(*port_, frame)) {
    port_->last_error = ENOBUFS;
    Counters::add(port_->counters.tx_would_block);
    return SendStatus::kWouldBlock;
  }
  Counters::add(port_->counters.tx_frames);
  return SendStatus::kOk;
}

std::size_t VirtualBus::receive(std::span<Frame> out) noexcept {
  if (!port_) return 0;
  const std::size_t n = port_->pop(out);
  Counters::add(port_->counters.rx_frames, n);
  return n;
}

bool VirtualBus::wait_readable(std::int64_t /*timeout_ns*/) noexcept { return pending() > 0; }

BusCounters VirtualBus::counters() const noexcept {
  return port_ ? port_->counters.snapshot() : BusCounters{};
}

int VirtualBus::last_error() const noexcept { return port_ ? port_->last_error : 0; }

std::size_t VirtualBus::pending() const noexcept { return port_ ? port_->count : 0; }

bool VirtualBus::is_fd() const noexcept { return port_ && port_->options.fd; }

}  // namespace servoloop::can
