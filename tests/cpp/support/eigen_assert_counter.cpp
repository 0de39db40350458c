#include "eigen_assert_counter.hpp"

#include <atomic>

namespace {
std::atomic<std::uint64_t> g_failures{0};
}  // namespace

namespace servoloop::detail {

void eigen_assert_failed(const char*, const char*, int) noexcept {
  g_failures.fetch_add(1, std::memory_order_relaxed);
}

}  // namespace servoloop::detail

namespace servoloop::test {

std::uint64_t eigen_assert_failures() noexcept { return g_failures.load(); }

}  // namespace servoloop::test
