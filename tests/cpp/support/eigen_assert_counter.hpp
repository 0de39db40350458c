#pragma once
// eigen_assert for the allocation tests (cpp/src/core/eigen_checks.hpp): a failed assertion, such
// as a heap allocation under Eigen::internal::set_is_malloc_allowed(false), is counted instead of
// aborting, so that a test both proves the check live and asserts that its code never trips it.
#include <cstdint>

namespace servoloop::test {

/// Failed eigen_assert checks since the process started, on any thread.
std::uint64_t eigen_assert_failures() noexcept;

}  // namespace servoloop::test
