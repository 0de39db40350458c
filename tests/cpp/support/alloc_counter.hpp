#pragma once
// Allocation counter for real-time-path tests: counts every operator new and (outside sanitizer
// builds) every malloc/calloc/realloc made while a guard is alive on any thread.
#include <cstdint>

namespace servoloop::test {

/// Allocations counted since the process started (only while counting is armed).
std::uint64_t allocation_count() noexcept;

/// Arms counting for its lifetime: `AllocationGuard g; run(); EXPECT_EQ(g.count(), 0u);`
class AllocationGuard {
 public:
  AllocationGuard() noexcept;
  ~AllocationGuard();
  AllocationGuard(const AllocationGuard&) = delete;
  AllocationGuard& operator=(const AllocationGuard&) = delete;
  /// Allocations since this guard was created.
  std::uint64_t count() const noexcept;

 private:
  std::uint64_t start_;
};

/// True when malloc itself is interposed (false in sanitizer builds, where only new is counted).
bool malloc_is_counted() noexcept;

}  // namespace servoloop::test
