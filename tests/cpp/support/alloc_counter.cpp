#include "alloc_counter.hpp"

#include <atomic>
#include <cstdlib>
#include <new>

#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
#define SERVOLOOP_COUNT_MALLOC 0
#else
#define SERVOLOOP_COUNT_MALLOC 1
#endif

namespace {
std::atomic<int> g_armed{0};
std::atomic<std::uint64_t> g_count{0};

inline void note_allocation() noexcept {
  if (g_armed.load(std::memory_order_relaxed) > 0) g_count.fetch_add(1, std::memory_order_relaxed);
}
}  // namespace

#if SERVOLOOP_COUNT_MALLOC
extern "C" {
void* __libc_malloc(std::size_t);
void* __libc_calloc(std::size_t, std::size_t);
void* __libc_realloc(void*, std::size_t);
void* malloc(std::size_t n) {
  note_allocation();
  return __libc_malloc(n);
}
void* calloc(std::size_t n, std::size_t m) {
  note_allocation();
  return __libc_calloc(n, m);
}
void* realloc(void* p, std::size_t n) {
  note_allocation();
  return __libc_realloc(p, n);
}
}
#endif

// operator new is counted in every build (under malloc interposition it is counted once more
// through malloc, which only makes the check stricter).
void* operator new(std::size_t n) {
  note_allocation();
  if (void* p = std::malloc(n ? n : 1)) return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t n) { return operator new(n); }
void* operator new(std::size_t n, const std::nothrow_t&) noexcept {
  note_allocation();
  return std::malloc(n ? n : 1);
}
void* operator new[](std::size_t n, const std::nothrow_t& t) noexcept { return operator new(n, t); }
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }

namespace servoloop::test {

std::uint64_t allocation_count() noexcept { return g_count.load(); }

AllocationGuard::AllocationGuard() noexcept : start_(g_count.load()) { g_armed.fetch_add(1); }
AllocationGuard::~AllocationGuard() { g_armed.fetch_sub(1); }
std::uint64_t AllocationGuard::count() const noexcept { return g_count.load() - start_; }

bool malloc_is_counted() noexcept { return SERVOLOOP_COUNT_MALLOC != 0; }

}  // namespace servoloop::test
