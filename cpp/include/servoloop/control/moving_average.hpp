#pragma once
// Moving average over the last N samples, y_k = (x_k + ... + x_k-N+1)/N: an FIR filter with
// N-1 zeros equally spaced on the unit circle (z = exp(2 pi i m/N), m = 1..N-1), all poles at
// z = 0, and a -3 dB cutoff near 0.443/(N dt) Hz for large N. The window is sized once;
// update() keeps a compensated running sum (no drift over long runs) and allocates nothing.
#include <cstdint>
#include <vector>

namespace servoloop::control {

/// Mean of the last window samples (the history before the first sample is 0, or reset()'s).
class MovingAverage {
 public:
  /// 1 <= window <= kMaxWindow; throws ConfigError otherwise.
  explicit MovingAverage(std::size_t window);

  /// A window this long is a configuration mistake, not a filter.
  static constexpr std::size_t kMaxWindow = 1'000'000;

  /// One sample; a non-finite x is counted and the output held (not entered in the window).
  double update(double x) noexcept;
  /// Fill the whole window with x (output x); ignored when not finite.
  void reset(double x = 0.0) noexcept;

  double output() const noexcept { return y_; }
  std::size_t window() const noexcept { return buffer_.size(); }
  std::uint64_t rejected_count() const noexcept { return rejected_; }

 private:
  void add(double x) noexcept;  // Neumaier-compensated sum_ += x
  std::vector<double> buffer_;
  std::size_t pos_ = 0;
  double sum_ = 0.0, compensation_ = 0.0, y_ = 0.0;
  std::uint64_t rejected_ = 0;
};

}  // namespace servoloop::control
