#include <gtest/gtest.h>

#include "servoloop/rt/stall_detector.hpp"

namespace {

using servoloop::rt::StallDetector;

TEST(StallDetector, ACounterThatAdvancesIsNeverStalled) {
  StallDetector d(100);
  for (std::uint64_t k = 0; k < 1000; ++k) EXPECT_FALSE(d.update(k, static_cast<std::int64_t>(k) * 90));
}

TEST(StallDetector, ACounterStillForLongerThanTheLimitIsStalledAndStaysSo) {
  StallDetector d(100);
  EXPECT_FALSE(d.update(7, 1000));
  for (std::int64_t t = 1020; t <= 1100; t += 20) EXPECT_FALSE(d.update(7, t)) << t;
  EXPECT_TRUE(d.update(7, 1101)) << "just past the limit";
  EXPECT_EQ(d.still_for_ns(1101), 101);
  EXPECT_TRUE(d.update(8, 1200)) << "latched: the thread came back, but too late";
  EXPECT_TRUE(d.stalled());
}

TEST(StallDetector, TheClockStartsAtTheLastAdvance) {
  StallDetector d(100);
  d.update(1, 0);
  d.update(2, 45);
  EXPECT_FALSE(d.update(2, 90));
  EXPECT_FALSE(d.update(2, 135));
  EXPECT_TRUE(d.update(2, 146));
}

TEST(StallDetector, AWatcherThatWasFrozenItselfRestartsTheWindow) {
  // The whole machine stopped for 300 ms (a VM paused, the guest descheduled): the loop has not
  // had its turn yet when the watcher wakes, so that time is not the loop's stall.
  StallDetector d(100);
  d.update(5, 0);
  EXPECT_FALSE(d.update(5, 300));
  EXPECT_FALSE(d.update(5, 340));
  EXPECT_FALSE(d.update(6, 360)) << "the loop came back";
  // A loop that really stays stuck after the freeze is still found.
  for (std::int64_t t = 380; t <= 460; t += 20) EXPECT_FALSE(d.update(6, t)) << t;
  EXPECT_TRUE(d.update(6, 480));
}

}  // namespace
