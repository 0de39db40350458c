#include <gtest/gtest.h>

#include <algorithm>
#include <random>
#include <vector>

#include "servoloop/rt/stats.hpp"

using servoloop::rt::DurationStats;

TEST(DurationStats, MeanMinMaxExact) {
  DurationStats s;
  for (std::int64_t v : {1000, 3000, 5000}) s.add(v);
  EXPECT_EQ(s.count(), 3u);
  EXPECT_DOUBLE_EQ(s.mean(), 3000.0);
  EXPECT_EQ(s.min(), 1000);
  EXPECT_EQ(s.max(), 5000);
}

TEST(DurationStats, QuantilesWithinBucketResolutionOfSortedSamples) {
  std::mt19937_64 rng(42);
  std::lognormal_distribution<double> dist(11.0, 1.0);  // ~60 us median, long tail
  DurationStats s;
  std::vector<std::int64_t> v;
  for (int i = 0; i < 20000; ++i) {
    const auto x = static_cast<std::int64_t>(dist(rng));
    v.push_back(x);
    s.add(x);
  }
  std::sort(v.begin(), v.end());
  for (double q : {0.5, 0.9, 0.99}) {
    const double truth = static_cast<double>(v[static_cast<std::size_t>(q * static_cast<double>(v.size() - 1))]);
    const double est = static_cast<double>(s.quantile(q));
    EXPECT_GE(est, truth * 0.999) << q;  // the upper edge of the bucket: never optimistic
    EXPECT_LE(est, truth * 1.10) << q;   // 8 buckets per octave: at most 9 % high
  }
}
