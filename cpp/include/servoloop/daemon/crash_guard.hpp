#pragma once
// The last line of defence inside the process: when servoloopd dies of a fatal signal (SIGSEGV,
// SIGBUS, SIGFPE, SIGILL, SIGABRT) or std::terminate (an exception reaching a noexcept frame),
// every drive is sent the disable frames encoded when the guard was armed, with nothing but
// Bus::send (a send(2) on the open SocketCAN socket) between the fault and the wire; then the
// process dies of the same signal. What cannot be caught (SIGKILL, the OOM killer, a power cut)
// is left to the drives' own command timeouts (docs/safety.md).
#include <cstddef>
#include <span>

#include "servoloop/can/bus.hpp"
#include "servoloop/can/frame.hpp"

namespace servoloop::daemon {

/// One pre-encoded frame and the bus it goes out on.
struct EmergencyFrame {
  can::Bus* bus = nullptr;
  can::Frame frame;
};

/// Arms the process-wide handlers with a copy of `frames` (at most kCapacity); one guard at a
/// time. Disarming (destruction) restores the previous handlers.
class CrashGuard {
 public:
  static constexpr std::size_t kCapacity = 256;

  explicit CrashGuard(std::span<const EmergencyFrame> frames);
  ~CrashGuard();
  CrashGuard(const CrashGuard&) = delete;
  CrashGuard& operator=(const CrashGuard&) = delete;

  /// Sends the armed frames now (async-signal-safe); returns how many the buses took.
  static std::size_t fire() noexcept;
};

}  // namespace servoloop::daemon
