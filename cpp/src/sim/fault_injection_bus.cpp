#include "servoloop/sim/fault_injection_bus.hpp"

#include <algorithm>
#include <array>

#include "servoloop/can/error_frame.hpp"
#include "servoloop/core/error.hpp"

namespace servoloop::sim {

namespace {

constexpr double clamp01(double p) noexcept { return p > 0.0 ? (p < 1.0 ? p : 1.0) : 0.0; }

}  // namespace

FaultInjectionBus::FaultInjectionBus(can::Bus& inner, std::uint64_t seed) noexcept : inner_(inner), rng_(seed) {}

// splitmix64 (Steele, Lea, Flood 2014): tiny, fully specified, so every platform draws the same.
std::uint64_t FaultInjectionBus::next_random() noexcept {
  std::uint64_t z = (rng_ += 0x9E3779B97F4A7C15ULL);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
  return z ^ (z >> 31);
}

double FaultInjectionBus::uniform() noexcept {
  return static_cast<double>(next_random() >> 11) * 0x1.0p-53;
}

void FaultInjectionBus::refuse_sends(std::uint64_t calls) noexcept { refuse_left_ = calls; }

bool FaultInjectionBus::inject_error(const can::Frame& error_frame) noexcept {
  if (pending_count_ == kMaxPendingErrors) return false;
  pending_[pending_count_++] = error_frame;
  return true;
}

bool FaultInjectionBus::inject_bus_off() noexcept { return inject_error(can::make_error_frame(can::kErrBusOff)); }

bool FaultInjectionBus::inject_error_passive() noexcept {
  const std::array<std::uint8_t, 8> d{0, can::kCtrlTxPassive, 0, 0, 0, 0, 128, 0};
  return inject_error(can::make_error_frame(can::kErrController | can::kErrCounters, d));
}

bool FaultInjectionBus::inject_restarted() noexcept {
  return inject_error(can::make_error_frame(can::kErrRestarted));
}

void FaultInjectionBus::set_receive_faults(double drop, double corrupt) noexcept {
  drop_ = clamp01(drop);
  corrupt_ = clamp01(corrupt);
}

void FaultInjectionBus::go_down(int err) noexcept {
  down_ = gone_ = true;
  reopen_due_ = false;
  health_ = can::mark_down(health_, err);
}

void FaultInjectionBus::come_back() noexcept { gone_ = false; }

bool FaultInjectionBus::needs_reopen() const noexcept { return (down_ && !reopen_due_) || inner_.needs_reopen(); }

void FaultInjectionBus::reopen() {
  if (gone_) throw CanError("FaultInjectionBus: the adapter is gone (injected); come_back() first");
  if (inner_.needs_reopen()) inner_.reopen();
  if (down_) reopen_due_ = true;
}

void FaultInjectionBus::adopt_reopen() noexcept {
  if (!reopen_due_) return;
  reopen_due_ = down_ = false;
  health_ = can::mark_reopened(health_);
}

bool FaultInjectionBus::refuse_call(std::size_t frames) noexcept {
  if (refuse_left_ == 0) return false;
  --refuse_left_;
  ++injected_.refused_calls;
  injected_.refused_frames += frames;
  last_error_ = ENOBUFS;
  return true;
}

can::SendStatus FaultInjectionBus::send(const can::Frame& frame) noexcept {
  adopt_reopen();
  if (down_) {
    ++tx_errors_;
    last_error_ = health_.down_errno;
    return can::SendStatus::kError;
  }
  if (refuse_call(1)) return can::SendStatus::kWouldBlock;
  last_error_ = 0;
  return inner_.send(frame);
}

std::size_t FaultInjectionBus::send_batch(std::span<const can::Frame> frames) noexcept {
  adopt_reopen();
  if (frames.empty()) return 0;
  if (down_) {
    ++tx_errors_;
    last_error_ = health_.down_errno;
    return 0;
  }
  if (refuse_call(frames.size())) return 0;
  last_error_ = 0;
  return inner_.send_batch(frames);
}

void FaultInjectionBus::apply_pending_errors() noexcept {
  for (std::size_t i = 0; i < pending_count_; ++i) {
    if (const auto e = can::decode_error_frame(pending_[i])) {
      health_ = can::update_health(health_, *e);
      ++injected_.injected_errors;
    }
  }
  pending_count_ = 0;
}

// A corrupted frame keeps its id (so it still reaches its drive) and gets one payload bit
// flipped, or, for an empty payload or one draw in four, a different length.
bool FaultInjectionBus::mangle(can::Frame& f) noexcept {
  if (drop_ > 0.0 && uniform() < drop_) {
    ++injected_.dropped;
    return false;
  }
  if (corrupt_ > 0.0 && uniform() < corrupt_) {
    ++injected_.corrupted;
    const std::uint64_t r = next_random();
    if (f.len == 0 || (r & 3) == 0) {
      const auto max_len = static_cast<std::uint64_t>(f.fd ? can::kMaxFdData : can::kMaxClassicData);
      f.len = static_cast<std::uint8_t>((f.len + 1 + (r >> 2) % max_len) % (max_len + 1));
    } else {
      const std::uint64_t bit = (r >> 2) % (static_cast<std::uint64_t>(f.len) * 8);
      f.data[bit / 8] = static_cast<std::uint8_t>(f.data[bit / 8] ^ (1U << (bit % 8)));
    }
  }
  return true;
}

std::size_t FaultInjectionBus::receive(std::span<can::Frame> out) noexcept {
  adopt_reopen();
  apply_pending_errors();
  std::size_t n = inner_.receive(out);
  if (down_) {
    injected_.lost_while_down += n;
    return 0;
  }
  std::size_t kept = 0;
  for (std::size_t i = 0; i < n; ++i) {
    if (mangle(out[i])) out[kept++] = out[i];
  }
  return kept;
}

bool FaultInjectionBus::wait_readable(std::int64_t timeout_ns) noexcept {
  return !down_ && inner_.wait_readable(timeout_ns);
}

can::BusCounters FaultInjectionBus::counters() const noexcept {
  can::BusCounters c = inner_.counters();
  c.tx_would_block += injected_.refused_calls;
  c.tx_errors += tx_errors_;
  c.rx_error_frames += injected_.injected_errors;
  return c;
}

int FaultInjectionBus::last_error() const noexcept { return last_error_ != 0 ? last_error_ : inner_.last_error(); }

can::BusHealth FaultInjectionBus::health() const noexcept {
  const can::BusHealth in = inner_.health();
  return in.state > health_.state ? in : health_;
}

}  // namespace servoloop::sim
