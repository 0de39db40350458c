#pragma once
// Actuator limits on a command: saturation and a rate limiter with separate rise and fall
// rates. Both are noexcept and allocation-free per sample; a non-finite input is counted and
// the previous output held (an actuator must never receive NaN). The jerk-limited setpoint
// filter is in jerk_limited_filter.hpp.
#include <cstdint>

namespace servoloop::control {

/// y = min(max(x, lo), hi).
class Saturation {
 public:
  /// lo <= hi, neither NaN (infinite bounds mean no bound); throws ConfigError otherwise.
  Saturation(double lower, double upper);

  /// The saturated input [u]; a non-finite x returns the previous output (initially the
  /// bound nearest 0).
  double update(double x) noexcept;
  /// True when the last valid input was outside [lower, upper].
  bool saturated() const noexcept { return saturated_; }
  double lower() const noexcept { return lower_; }
  double upper() const noexcept { return upper_; }
  double output() const noexcept { return y_; }
  /// Non-finite inputs ignored since construction.
  std::uint64_t rejected_count() const noexcept { return rejected_; }

 private:
  double lower_, upper_, y_;
  bool saturated_ = false;
  std::uint64_t rejected_ = 0;
};

/// y_k = y_k-1 + min(max(x_k - y_k-1, -fall dt), rise dt): the output rises at most at
/// rise_rate and falls at most at fall_rate.
class RateLimiter {
 public:
  /// rise_rate, fall_rate > 0 [u/s] (+inf = unlimited), dt_s finite > 0, initial finite;
  /// throws ConfigError otherwise.
  RateLimiter(double rise_rate, double fall_rate, double dt_s, double initial = 0.0);

  /// One sample; a non-finite x is counted and the output held.
  double update(double x) noexcept;
  /// Start again from output y [u] (ignored when not finite).
  void reset(double y = 0.0) noexcept;
  double output() const noexcept { return y_; }
  /// True when the last valid input was rate limited.
  bool limited() const noexcept { return limited_; }
  std::uint64_t rejected_count() const noexcept { return rejected_; }
  double rise_rate() const noexcept { return rise_; }
  double fall_rate() const noexcept { return fall_; }

 private:
  double rise_, fall_, dt_s_, y_;
  bool limited_ = false;
  std::uint64_t rejected_ = 0;
};

}  // namespace servoloop::control
