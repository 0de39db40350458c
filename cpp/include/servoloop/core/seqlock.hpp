#pragma once
// Seqlock mailbox: one writer publishes the latest value, any number of readers take consistent
// snapshots. The writer never waits (the RT thread can be either side); readers retry while a
// write is in progress. The payload is copied word by word through atomics, so the protocol is
// free of data races under the C++ memory model. No fences (TSan does not model them): each
// payload store is a release, ordering the odd sequence number before it; each payload load an
// acquire, ordering the closing sequence load after it (Boehm, "Can seqlocks get along with
// programming language memory models?", 2012). On x86 both compile to plain moves.
#include <atomic>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <type_traits>

namespace servoloop {

template <typename T>
class Seqlock {
  static_assert(std::is_trivially_copyable_v<T>, "Seqlock holds trivially copyable values");
  static constexpr std::size_t kWords = (sizeof(T) + sizeof(std::uint64_t) - 1) / sizeof(std::uint64_t);

 public:
  Seqlock() noexcept { store(T{}); }
  explicit Seqlock(const T& v) noexcept { store(v); }

  /// Writer: publish v. Single writer only. Wait-free.
  void store(const T& v) noexcept {
    std::uint64_t words[kWords] = {};
    std::memcpy(words, &v, sizeof(T));
    const std::uint64_t s = seq_.load(std::memory_order_relaxed);
    seq_.store(s + 1, std::memory_order_relaxed);
    for (std::size_t i = 0; i < kWords; ++i) data_[i].store(words[i], std::memory_order_release);
    seq_.store(s + 2, std::memory_order_release);
  }

  /// Reader: a consistent copy of the last published value.
  T load() const noexcept {
    std::uint64_t words[kWords];
    for (;;) {
      const std::uint64_t s0 = seq_.load(std::memory_order_acquire);
      if (s0 & 1U) continue;
      for (std::size_t i = 0; i < kWords; ++i) words[i] = data_[i].load(std::memory_order_acquire);
      if (seq_.load(std::memory_order_relaxed) == s0) break;
    }
    T out;
    std::memcpy(&out, words, sizeof(T));
    return out;
  }

  /// Number of stores so far (changes whenever a new value is published).
  std::uint64_t version() const noexcept { return seq_.load(std::memory_order_acquire) / 2; }

 private:
  std::atomic<std::uint64_t> seq_{0};
  std::atomic<std::uint64_t> data_[kWords];
};

}  // namespace servoloop
