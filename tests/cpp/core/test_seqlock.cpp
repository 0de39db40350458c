#include <gtest/gtest.h>

#include <atomic>
#include <thread>

#include "servoloop/core/seqlock.hpp"

namespace {
struct Pair {
  std::uint64_t a = 0;
  std::uint64_t b = 0;  // always == ~a when written: a torn read breaks the relation
  double pad[5] = {};
};
}  // namespace

TEST(Seqlock, StoreThenLoadAndVersion) {
  servoloop::Seqlock<Pair> box;
  const auto v0 = box.version();
  box.store({7, ~7ULL, {}});
  EXPECT_EQ(box.load().a, 7u);
  EXPECT_EQ(box.version(), v0 + 1);
}

TEST(Seqlock, ReadersNeverSeeTornValues) {
  servoloop::Seqlock<Pair> box(Pair{0, ~0ULL, {}});
  std::atomic<bool> reading{false}, done{false};
  std::thread writer([&] {
    // On a loaded machine the writer could otherwise finish before the reader ran at all.
    while (!reading) std::this_thread::yield();
    for (std::uint64_t i = 1; i < 100000; ++i) box.store({i, ~i, {}});
    done = true;
  });
  std::uint64_t reads = 0;
  reading = true;
  do {
    const Pair p = box.load();
    ASSERT_EQ(p.b, ~p.a);
    ++reads;
  } while (!done);
  writer.join();
  EXPECT_GT(reads, 0u);
  EXPECT_EQ(box.load().a, 99999u);
}
