#pragma once
// Liveness of the control thread, seen from another thread: the loop's cycle counter must keep
// advancing. Fed from a non-real-time thread (the daemon's socket thread) with the counter it
// reads from the loop's published status.
#include <cstdint>

namespace servoloop::rt {

class StallDetector {
 public:
  /// limit_ns: how long the counter may stand still before it counts as stalled [ns] (> 0).
  explicit StallDetector(std::int64_t limit_ns) noexcept : limit_ns_(limit_ns) {}

  /// The latest counter, read at now_ns; true from the first call at which it has not advanced
  /// for longer than the limit (it stays true: a stall is latched). A gap of more than half the
  /// limit since the previous call means the watcher itself was not running (the whole process
  /// or machine was frozen, and the loop may not have had its turn yet): the window restarts
  /// instead of counting that time against the loop.
  bool update(std::uint64_t counter, std::int64_t now_ns) noexcept {
    const bool watcher_was_frozen = seen_ && now_ns - last_update_ns_ > limit_ns_ / 2;
    last_update_ns_ = now_ns;
    if (!seen_ || counter != counter_ || watcher_was_frozen) {
      seen_ = true;
      counter_ = counter;
      since_ns_ = now_ns;
      return stalled_;
    }
    if (now_ns - since_ns_ > limit_ns_) stalled_ = true;
    return stalled_;
  }

  bool stalled() const noexcept { return stalled_; }
  /// How long the counter had not advanced at the last update [ns].
  std::int64_t still_for_ns(std::int64_t now_ns) const noexcept { return seen_ ? now_ns - since_ns_ : 0; }

 private:
  std::int64_t limit_ns_;
  bool seen_ = false;
  bool stalled_ = false;
  std::uint64_t counter_ = 0;
  std::int64_t since_ns_ = 0;
  std::int64_t last_update_ns_ = 0;
};

}  // namespace servoloop::rt
