#pragma once
// Monotonic time in integer nanoseconds and timespec arithmetic for absolute-deadline sleeping.
#include <cstdint>
#include <ctime>

namespace servoloop {

inline constexpr std::int64_t kNsPerSec = 1'000'000'000;

/// CLOCK_MONOTONIC now [ns].
inline std::int64_t monotonic_ns() noexcept {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * kNsPerSec + ts.tv_nsec;
}

/// CLOCK_REALTIME now [ns] (the clock of kernel receive timestamps).
inline std::int64_t realtime_ns() noexcept {
  timespec ts{};
  clock_gettime(CLOCK_REALTIME, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * kNsPerSec + ts.tv_nsec;
}

constexpr timespec to_timespec(std::int64_t ns) noexcept {
  return timespec{static_cast<time_t>(ns / kNsPerSec), static_cast<long>(ns % kNsPerSec)};
}

/// Sleep until the absolute CLOCK_MONOTONIC time t_ns, resuming after signals.
inline void sleep_until_ns(std::int64_t t_ns) noexcept {
  const timespec ts = to_timespec(t_ns);
  while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) != 0) {
  }
}

}  // namespace servoloop
