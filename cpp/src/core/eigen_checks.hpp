#pragma once
// Eigen's configuration for the targets that CMake builds with servoloop_eigen_checks()
// (cmake/EigenChecks.cmake): the lti library, and the test binaries that prove code allocation-free.
// CMake forces this header into every translation unit of such a target (-include) and defines
// EIGEN_RUNTIME_NO_MALLOC for it, so that all of a target sees one configuration; never include it
// by hand, nor set either per file.
//  - EIGEN_RUNTIME_NO_MALLOC lets tests forbid heap use (Eigen::internal::set_is_malloc_allowed).
//  - eigen_assert stays live in Release builds, so that check (and Eigen's dimension checks) is
//    reported instead of vanishing under NDEBUG. The lti code is design-time or small fixed-work
//    observer steps, where the branch costs nothing.
// A failed assertion calls servoloop::detail::eigen_assert_failed, defined once per program: the
// lti library aborts with a message (cpp/src/lti/state_space.cpp); the allocation tests count
// (tests/cpp/support/eigen_assert_counter.cpp) so that a test can assert on the count.
namespace servoloop::detail {
void eigen_assert_failed(const char* condition, const char* file, int line) noexcept;
}  // namespace servoloop::detail

#define eigen_assert(x)                                                      \
  do {                                                                       \
    if (!static_cast<bool>(x))                                               \
      ::servoloop::detail::eigen_assert_failed(#x, __FILE__, __LINE__);      \
  } while (false)
