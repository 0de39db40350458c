#pragma once
// BusReopener: brings a bus that went down (adapter unplugged, interface down) back, from a
// non-real-time thread, with exponential backoff. It never sleeps: the caller polls it with the
// time now (e.g. from the daemon's service loop every few tens of ms) and it decides whether an
// attempt is due. The control loop meanwhile keeps its period, sees kDown and holds its fault.
#include <cstdint>
#include <string>

#include "servoloop/can/bus.hpp"

namespace servoloop::can {

/// Delays between reopen attempts: initial, then times factor after each failure, at most max.
struct BackoffParams {
  std::int64_t initial_ns = 100'000'000;  ///< first retry delay [ns]
  std::int64_t max_ns = 5'000'000'000;    ///< longest retry delay [ns]
  double factor = 2.0;                    ///< growth per failed attempt (>= 1)
};

/// What one poll() did.
enum class ReopenOutcome : std::uint8_t {
  kHealthy,   ///< the bus does not need a reopen
  kWaiting,   ///< down, but the backoff has not elapsed
  kReopened,  ///< reopen() succeeded (the owner adopts the new socket at its next receive/send)
  kFailed,    ///< reopen() threw; retried after the next delay
};

/// Name of an outcome ("healthy", "waiting", "reopened", "failed").
std::string_view to_string(ReopenOutcome o) noexcept;

class BusReopener {
 public:
  /// Throws ConfigError for a non-positive delay, max < initial, or factor < 1.
  explicit BusReopener(Bus& bus, BackoffParams params = {});

  /// Attempt a reopen when the bus needs one and the delay since the last failure has passed
  /// (the first attempt after a bus goes down is immediate). now_ns: a monotonic time [ns].
  ReopenOutcome poll(std::int64_t now_ns);

  /// Reopen attempts made so far.
  std::uint64_t attempts() const noexcept { return attempts_; }
  /// Successful reopens so far.
  std::uint64_t reopens() const noexcept { return reopens_; }
  /// Delay before the next attempt after a failure [ns] (initial while nothing failed).
  std::int64_t current_delay_ns() const noexcept { return delay_ns_; }
  /// Earliest time of the next attempt [ns] (meaningful after a failure).
  std::int64_t next_attempt_ns() const noexcept { return next_ns_; }
  /// What the last failed attempt said (empty when none failed since the last success).
  const std::string& last_failure() const noexcept { return last_failure_; }

 private:
  Bus& bus_;
  BackoffParams params_;
  std::int64_t delay_ns_;
  std::int64_t next_ns_ = 0;
  bool failing_ = false;
  std::uint64_t attempts_ = 0, reopens_ = 0;
  std::string last_failure_;
};

}  // namespace servoloop::can
