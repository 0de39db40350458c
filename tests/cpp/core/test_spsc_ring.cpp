#include <gtest/gtest.h>

#include <thread>

#include "alloc_counter.hpp"
#include "servoloop/core/spsc_ring.hpp"

using servoloop::SpscRing;

TEST(SpscRing, RoundsCapacityUpToPowerOfTwo) {
  EXPECT_EQ(SpscRing<int>(5).capacity(), 8u);
  EXPECT_EQ(SpscRing<int>(8).capacity(), 8u);
  EXPECT_EQ(SpscRing<int>(0).capacity(), 2u);
}

TEST(SpscRing, FifoOrderAndCountedDropsWhenFull) {
  SpscRing<int> ring(4);
  for (int i = 0; i < 4; ++i) EXPECT_TRUE(ring.push(i));
  EXPECT_FALSE(ring.push(99));
  EXPECT_FALSE(ring.push(100));
  EXPECT_EQ(ring.dropped(), 2u);
  int v = -1;
  for (int i = 0; i < 4; ++i) {
    ASSERT_TRUE(ring.pop(v));
    EXPECT_EQ(v, i);
  }
  EXPECT_FALSE(ring.pop(v));
}

TEST(SpscRing, PushAndPopAllocateNothing) {
  SpscRing<double> ring(64);
  servoloop::test::AllocationGuard guard;
  double v = 0;
  for (int i = 0; i < 1000; ++i) {
    ring.push(i);
    ring.pop(v);
  }
  EXPECT_EQ(guard.count(), 0u);
}

TEST(SpscRing, TwoThreadsTransferEveryRecordInOrder) {
  // Run under TSan in CI: any missing acquire/release shows up as a race report.
  SpscRing<std::uint64_t> ring(256);
  constexpr std::uint64_t kN = 200000;
  std::uint64_t refused = 0;  // pushes the producer saw fail (scheduling decides how many)
  std::thread producer([&] {
    for (std::uint64_t i = 0; i < kN;) {
      if (ring.push(i)) {
        ++i;
      } else {
        ++refused;
      }
    }
  });
  std::uint64_t expected = 0, v = 0;
  while (expected < kN) {
    if (ring.pop(v)) {
      ASSERT_EQ(v, expected);
      ++expected;
    }
  }
  producer.join();
  EXPECT_EQ(ring.dropped(), refused);  // every refused push is counted, none silently
}
