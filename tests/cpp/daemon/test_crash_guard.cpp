// CrashGuard in a child process that really dies: the parent reads what the child's bus sent
// (a pipe stands in for the CAN socket: send(2) and write(2) are the same kind of call) and how
// it died. A real daemon on vcan is tests/vcan/test_daemon_stop.py.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <cstring>
#include <functional>
#include <stdexcept>
#include <vector>

#include "daemon/factories.hpp"
#include "servoloop/core/error.hpp"
#include "servoloop/daemon/crash_guard.hpp"
#include "servoloop/daemon/runtime.hpp"

namespace {

using namespace servoloop;

// A Bus whose send() writes the frame's id, length and bytes to a pipe.
class PipeBus final : public can::Bus {
 public:
  explicit PipeBus(int fd) : fd_(fd) {}
  can::SendStatus send(const can::Frame& f) noexcept override {
    std::array<std::uint8_t, 4 + 1 + 8> rec{};
    std::memcpy(rec.data(), &f.id, 4);
    rec[4] = f.len;
    std::memcpy(rec.data() + 5, f.data.data(), 8);
    return ::write(fd_, rec.data(), rec.size()) == static_cast<ssize_t>(rec.size()) ? can::SendStatus::kOk
                                                                                     : can::SendStatus::kError;
  }
  std::size_t receive(std::span<can::Frame>) noexcept override { return 0; }
  bool wait_readable(std::int64_t) noexcept override { return false; }
  can::BusCounters counters() const noexcept override { return {}; }
  int last_error() const noexcept override { return 0; }

 private:
  int fd_;
};

struct Death {
  int signal = 0;                   // what the child died of (0: it exited)
  std::vector<can::Frame> frames;   // what its bus sent
};

// Runs `die` in a child whose CrashGuard holds `frames` (on a PipeBus), and reports its end.
Death die_with_guard(const std::vector<can::Frame>& frames, const std::function<void()>& die) {
  int fds[2];
  EXPECT_EQ(::pipe(fds), 0);
  const pid_t pid = ::fork();
  if (pid == 0) {
    ::close(fds[0]);
    PipeBus bus(fds[1]);
    std::vector<daemon::EmergencyFrame> armed;
    for (const can::Frame& f : frames) armed.push_back({&bus, f});
    const daemon::CrashGuard guard(armed);
    die();
    ::_exit(0);
  }
  ::close(fds[1]);
  Death d;
  std::array<std::uint8_t, 13> rec{};
  while (::read(fds[0], rec.data(), rec.size()) == static_cast<ssize_t>(rec.size())) {
    can::Frame f;
    std::memcpy(&f.id, rec.data(), 4);
    f.len = rec[4];
    std::memcpy(f.data.data(), rec.data() + 5, 8);
    d.frames.push_back(f);
  }
  ::close(fds[0]);
  int status = 0;
  EXPECT_EQ(::waitpid(pid, &status, 0), pid);
  d.signal = WIFSIGNALED(status) ? WTERMSIG(status) : 0;
  return d;
}

std::vector<can::Frame> two_frames() {
  constexpr std::array<std::uint8_t, 8> kExitMotorMode{0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFD};
  return {can::Frame::classic(0x001, kExitMotorMode), can::Frame::classic(0x080, {})};
}

void expect_sent(const Death& d, const std::vector<can::Frame>& want) {
  ASSERT_EQ(d.frames.size(), want.size());
  for (std::size_t i = 0; i < want.size(); ++i) {
    EXPECT_EQ(d.frames[i].id, want[i].id) << i;
    EXPECT_EQ(d.frames[i].len, want[i].len) << i;
    EXPECT_EQ(std::memcmp(d.frames[i].data.data(), want[i].data.data(), want[i].len), 0) << i;
  }
}

// What an exception escaping the noexcept control loop does: std::terminate.
[[noreturn]] void terminate_like_an_escaped_exception() { std::terminate(); }

TEST(CrashGuard, FatalSignalsSendTheFramesThenKillTheProcessWithTheSameSignal) {
  for (const int sig : {SIGSEGV, SIGBUS, SIGFPE, SIGILL, SIGABRT}) {
    SCOPED_TRACE(sig);
    const Death d = die_with_guard(two_frames(), [sig] { ::raise(sig); });
    EXPECT_EQ(d.signal, sig);
    expect_sent(d, two_frames());
  }
}

TEST(CrashGuard, AbortAndStdTerminateSendTheFramesOnce) {
  const Death aborted = die_with_guard(two_frames(), [] { std::abort(); });
  EXPECT_EQ(aborted.signal, SIGABRT);
  expect_sent(aborted, two_frames());
  const Death terminated = die_with_guard(two_frames(), [] { terminate_like_an_escaped_exception(); });
  EXPECT_EQ(terminated.signal, SIGABRT) << "std::terminate -> the guard -> abort";
  expect_sent(terminated, two_frames());
}

TEST(CrashGuard, ACleanExitSendsNothingAndTheGuardIsOneAtATime) {
  const Death clean = die_with_guard(two_frames(), [] {});
  EXPECT_EQ(clean.signal, 0);
  EXPECT_TRUE(clean.frames.empty());
  {
    const daemon::CrashGuard first({});
    EXPECT_THROW(daemon::CrashGuard second({}), Error);
  }
  EXPECT_NO_THROW(daemon::CrashGuard again({}));
  EXPECT_THROW(daemon::CrashGuard big(std::vector<daemon::EmergencyFrame>(daemon::CrashGuard::kCapacity + 1)), Error);
}

}  // namespace
