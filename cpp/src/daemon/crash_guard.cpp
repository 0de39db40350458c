#include "servoloop/daemon/crash_guard.hpp"

#include <signal.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cstdlib>
#include <exception>

#include "servoloop/core/error.hpp"

namespace servoloop::daemon {
namespace {

constexpr std::array kFatalSignals{SIGSEGV, SIGBUS, SIGFPE, SIGILL, SIGABRT};

// Plain static storage: the handlers read it with no allocation and no lock.
std::array<EmergencyFrame, CrashGuard::kCapacity> g_frames{};
std::atomic<std::size_t> g_count{0};
std::atomic<bool> g_armed{false};
std::atomic<bool> g_fired{false};  // once: a fault inside fire() must not recurse
std::array<struct sigaction, kFatalSignals.size()> g_previous{};
std::terminate_handler g_previous_terminate = nullptr;

extern "C" void on_fatal_signal(int sig) {
  CrashGuard::fire();
  // SA_RESETHAND put the default action back: re-raise so the process dies of this signal
  // (core dump, exit status) once the handler returns.
  ::raise(sig);
}

[[noreturn]] void on_terminate() noexcept {
  CrashGuard::fire();
  std::abort();  // the default action of SIGABRT is restored in fire(): no second round
}

}  // namespace

std::size_t CrashGuard::fire() noexcept {
  if (g_fired.exchange(true)) return 0;
  std::size_t sent = 0;
  const std::size_t n = g_count.load(std::memory_order_acquire);
  for (std::size_t i = 0; i < n; ++i) {
    if (g_frames[i].bus != nullptr && g_frames[i].bus->send(g_frames[i].frame) == can::SendStatus::kOk) ++sent;
  }
  ::signal(SIGABRT, SIG_DFL);
  return sent;
}

CrashGuard::CrashGuard(std::span<const EmergencyFrame> frames) {
  if (frames.size() > kCapacity) {
    throw Error("CrashGuard: " + std::to_string(frames.size()) + " frames, at most " + std::to_string(kCapacity));
  }
  if (g_armed.exchange(true)) throw Error("CrashGuard: one guard at a time");
  std::copy(frames.begin(), frames.end(), g_frames.begin());
  g_count.store(frames.size(), std::memory_order_release);
  g_fired.store(false);
  struct sigaction sa {};
  sa.sa_handler = on_fatal_signal;
  sigemptyset(&sa.sa_mask);
  sa.sa_flags = static_cast<int>(SA_RESETHAND);
  for (std::size_t i = 0; i < kFatalSignals.size(); ++i) sigaction(kFatalSignals[i], &sa, &g_previous[i]);
  g_previous_terminate = std::set_terminate(on_terminate);
}

CrashGuard::~CrashGuard() {
  std::set_terminate(g_previous_terminate);
  for (std::size_t i = 0; i < kFatalSignals.size(); ++i) sigaction(kFatalSignals[i], &g_previous[i], nullptr);
  g_count.store(0, std::memory_order_release);
  g_armed.store(false);
}

}  // namespace servoloop::daemon
