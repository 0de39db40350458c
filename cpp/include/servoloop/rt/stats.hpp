#pragma once
// Timing statistics gathered inside the control loop: O(1), allocation-free updates; a fixed
// log-spaced histogram gives percentiles without storing samples.
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>

namespace servoloop::rt {

/// Running count/min/max/mean and a histogram of durations [ns].
class DurationStats {
 public:
  /// Buckets: [0,1us) then 8 buckets per octave up to ~4.3 s.
  static constexpr int kBucketsPerOctave = 8;
  static constexpr int kOctaves = 22;
  static constexpr int kBuckets = 1 + kBucketsPerOctave * kOctaves;

  void add(std::int64_t ns) noexcept {
    if (ns < 0) ns = 0;
    ++count_;
    sum_ += static_cast<double>(ns);
    min_ = std::min(min_, ns);
    max_ = std::max(max_, ns);
    ++buckets_[static_cast<std::size_t>(bucket_of(ns))];
  }

  std::uint64_t count() const noexcept { return count_; }
  std::int64_t min() const noexcept { return count_ ? min_ : 0; }
  std::int64_t max() const noexcept { return count_ ? max_ : 0; }
  double mean() const noexcept { return count_ ? sum_ / static_cast<double>(count_) : 0.0; }

  /// Upper edge of the bucket holding the q-quantile (0 < q <= 1) [ns]; within 9 % of the truth.
  std::int64_t quantile(double q) const noexcept {
    if (count_ == 0) return 0;
    const auto target = static_cast<std::uint64_t>(std::ceil(q * static_cast<double>(count_)));
    std::uint64_t seen = 0;
    for (int b = 0; b < kBuckets; ++b) {
      seen += buckets_[static_cast<std::size_t>(b)];
      if (seen >= target) return std::min(upper_edge(b), max_);
    }
    return max_;
  }

 private:
  static int bucket_of(std::int64_t ns) noexcept {
    if (ns < 1000) return 0;
    const double octaves = std::log2(static_cast<double>(ns) / 1000.0);
    const int b = 1 + static_cast<int>(octaves * kBucketsPerOctave);
    return std::min(b, kBuckets - 1);
  }
  static std::int64_t upper_edge(int b) noexcept {
    if (b == 0) return 1000;
    return static_cast<std::int64_t>(1000.0 * std::exp2(static_cast<double>(b) / kBucketsPerOctave));
  }

  std::uint64_t count_ = 0;
  double sum_ = 0.0;
  std::int64_t min_ = std::numeric_limits<std::int64_t>::max();
  std::int64_t max_ = 0;
  std::array<std::uint32_t, kBuckets> buckets_{};
};

/// Summary of DurationStats that fits in a mailbox (published by the loop, read by clients).
struct DurationSummary {
  std::uint64_t count = 0;
  double mean_ns = 0;
  std::int64_t min_ns = 0, max_ns = 0, p50_ns = 0, p99_ns = 0, p999_ns = 0;

  static DurationSummary of(const DurationStats& s) noexcept {
    return {s.count(), s.mean(), s.min(), s.max(), s.quantile(0.5), s.quantile(0.99), s.quantile(0.999)};
  }
};

}  // namespace servoloop::rt
