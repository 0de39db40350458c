#pragma once
// Included first by every lti translation unit (and its tests) so that all of them see the same
// Eigen configuration:
//  - EIGEN_RUNTIME_NO_MALLOC lets tests forbid heap use inside observer steps
//    (Eigen::internal::set_is_malloc_allowed(false));
//  - eigen_assert stays active in Release builds of this area, so that the check above (and
//    Eigen's dimension checks) abort with a message instead of vanishing under NDEBUG. The area's
//    code is design-time or small fixed-work observer steps, where the branch costs nothing.
#ifndef EIGEN_RUNTIME_NO_MALLOC
#define EIGEN_RUNTIME_NO_MALLOC
#endif

namespace servoloop::lti::detail {
[[noreturn]] void eigen_assert_failed(const char* condition, const char* file, int line) noexcept;
}  // namespace servoloop::lti::detail

#ifndef eigen_assert
#define eigen_assert(x)                                                            \
  do {                                                                             \
    if (!static_cast<bool>(x))                                                     \
      ::servoloop::lti::detail::eigen_assert_failed(#x, __FILE__, __LINE__);       \
  } while (false)
#endif
