#include "servoloop/daemon/frame_tap.hpp"

#include "servoloop/core/time.hpp"

namespace servoloop::daemon {

void FrameTap::record(std::uint8_t bus, bool received, const can::Frame& frame, std::int64_t t_ns) noexcept {
  if (!enabled()) return;
  if (pushing_.exchange(true, std::memory_order_acquire)) {
    contended_.fetch_add(1, std::memory_order_relaxed);
    return;
  }
  ring_.push(TappedFrame{t_ns, bus, received, frame});
  pushing_.store(false, std::memory_order_release);
}

can::SendStatus TappedBus::send(const can::Frame& frame) noexcept {
  const can::SendStatus s = inner_->send(frame);
  if (s == can::SendStatus::kOk && tap_.enabled()) tap_.record(index_, false, frame, monotonic_ns());
  return s;
}

std::size_t TappedBus::send_batch(std::span<const can::Frame> frames) noexcept {
  const std::size_t n = inner_->send_batch(frames);
  if (n > 0 && tap_.enabled()) {
    const std::int64_t t = monotonic_ns();
    for (std::size_t i = 0; i < n; ++i) tap_.record(index_, false, frames[i], t);
  }
  return n;
}

std::size_t TappedBus::receive(std::span<can::Frame> out) noexcept {
  const std::size_t n = inner_->receive(out);
  if (n > 0 && tap_.enabled()) {
    const std::int64_t t = monotonic_ns();
    for (std::size_t i = 0; i < n; ++i) tap_.record(index_, true, out[i], t);
  }
  return n;
}

}  // namespace servoloop::daemon
