// SdNotify: systemd's notification protocol, received here on real AF_UNIX datagram sockets (a
// path and an abstract name) as systemd receives it. tests/vcan/test_daemon_notify.py runs the
// real daemon against such a socket; tests/python/test_systemd_unit.py checks the unit.
#include <gtest/gtest.h>
#include <poll.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <array>
#include <atomic>
#include <cstdlib>
#include <filesystem>
#include <optional>
#include <string>

#include "servoloop/daemon/sd_notify.hpp"

namespace {

using servoloop::daemon::SdNotify;
namespace fs = std::filesystem;

constexpr std::int64_t kMs = 1'000'000;

// Sets the notify environment for one test and restores what was there.
class NotifyEnv {
 public:
  NotifyEnv() {
    for (std::size_t i = 0; i < kNames.size(); ++i) {
      const char* v = std::getenv(kNames[i]);
      saved_[i] = v != nullptr ? std::optional<std::string>(v) : std::nullopt;
      ::unsetenv(kNames[i]);
    }
  }
  ~NotifyEnv() {
    for (std::size_t i = 0; i < kNames.size(); ++i) {
      if (saved_[i]) ::setenv(kNames[i], saved_[i]->c_str(), 1);
      else ::unsetenv(kNames[i]);
    }
  }
  NotifyEnv(const NotifyEnv&) = delete;
  NotifyEnv& operator=(const NotifyEnv&) = delete;
  void set(const char* name, const std::string& value) { ::setenv(name, value.c_str(), 1); }

 private:
  static constexpr std::array<const char*, 3> kNames{"NOTIFY_SOCKET", "WATCHDOG_USEC", "WATCHDOG_PID"};
  std::array<std::optional<std::string>, 3> saved_;
};

// A datagram socket bound where systemd would listen: a path, or "@name" (abstract).
class Receiver {
 public:
  explicit Receiver(const std::string& address) : address_(address) {
    fd_ = ::socket(AF_UNIX, SOCK_DGRAM | SOCK_CLOEXEC, 0);
    sockaddr_un addr{};
    addr.sun_family = AF_UNIX;
    address.copy(addr.sun_path, address.size());
    if (address[0] == '@') addr.sun_path[0] = '\0';
    const auto len = static_cast<socklen_t>(offsetof(sockaddr_un, sun_path) + address.size());
    bound_ = fd_ >= 0 && ::bind(fd_, reinterpret_cast<const sockaddr*>(&addr), len) == 0;
  }
  ~Receiver() {
    if (fd_ >= 0) ::close(fd_);
    if (address_[0] == '/') ::unlink(address_.c_str());
  }
  Receiver(const Receiver&) = delete;
  Receiver& operator=(const Receiver&) = delete;

  bool bound() const { return bound_; }
  /// The next datagram, if one arrives within timeout_ms.
  std::optional<std::string> next(int timeout_ms = 1000) {
    pollfd p{fd_, POLLIN, 0};
    if (::poll(&p, 1, timeout_ms) != 1) return std::nullopt;
    char buf[4096];
    const ssize_t n = ::recv(fd_, buf, sizeof(buf), 0);
    return n >= 0 ? std::optional<std::string>(std::string(buf, static_cast<std::size_t>(n))) : std::nullopt;
  }
  /// Datagrams waiting now.
  int drain() {
    int n = 0;
    while (next(0)) ++n;
    return n;
  }

 private:
  std::string address_;
  int fd_ = -1;
  bool bound_ = false;
};

fs::path scratch_dir() {
  static std::atomic<int> n{0};
  const fs::path d =
      fs::temp_directory_path() / ("servoloop-notify-" + std::to_string(::getpid()) + "-" + std::to_string(n++));
  fs::create_directories(d);
  return d;
}

TEST(SdNotify, WithoutNotifySocketEveryCallDoesNothing) {
  NotifyEnv env;
  env.set("WATCHDOG_USEC", "1000000");
  SdNotify n;
  n.ready("running");
  n.status("x");
  n.watchdog(0);
  n.stopping();
  EXPECT_FALSE(n.enabled());
  EXPECT_EQ(n.watchdog_timeout_ns(), 0);
  EXPECT_EQ(n.sent(), 0u);
  EXPECT_EQ(n.errors(), 0u);
}

TEST(SdNotify, APathSocketReceivesEachMessageByteExact) {
  NotifyEnv env;
  const fs::path dir = scratch_dir();
  const std::string path = (dir / "notify.sock").string();
  Receiver systemd(path);
  ASSERT_TRUE(systemd.bound()) << path;
  env.set("NOTIFY_SOCKET", path);
  SdNotify n;
  EXPECT_TRUE(n.enabled());
  n.ready("running 1 joint(s) at 1000 Hz; socket /run/servoloop/servoloopd.sock");
  EXPECT_EQ(systemd.next(), "READY=1\nSTATUS=running 1 joint(s) at 1000 Hz; socket /run/servoloop/servoloopd.sock\n"
                            "MAINPID=" + std::to_string(::getpid()));
  n.status("stalled\nexiting 4");
  EXPECT_EQ(systemd.next(), "STATUS=stalled exiting 4") << "a newline in a value would start another assignment";
  n.stopping();
  EXPECT_EQ(systemd.next(), "STOPPING=1");
  EXPECT_EQ(n.sent(), 3u);
  EXPECT_EQ(n.errors(), 0u);
  fs::remove_all(dir);
}

TEST(SdNotify, AnAbstractSocketIsNamedWithAnAt) {
  NotifyEnv env;
  const std::string name = "@servoloop-test-notify-" + std::to_string(::getpid());
  Receiver systemd(name);
  ASSERT_TRUE(systemd.bound()) << name;
  env.set("NOTIFY_SOCKET", name);
  SdNotify n;
  n.stopping();
  EXPECT_EQ(systemd.next(), "STOPPING=1");
  EXPECT_EQ(n.sent(), 1u);
}

TEST(SdNotify, WatchdogIsSentAtMostOncePerHalfTimeoutOfTheGivenClock) {
  NotifyEnv env;
  const std::string name = "@servoloop-test-watchdog-" + std::to_string(::getpid());
  Receiver systemd(name);
  ASSERT_TRUE(systemd.bound());
  env.set("NOTIFY_SOCKET", name);
  env.set("WATCHDOG_USEC", "2000000");
  SdNotify n;
  EXPECT_EQ(n.watchdog_timeout_ns(), 2000 * kMs);
  const std::int64_t t0 = 123'456 * kMs;
  const std::int64_t ticks_ms[] = {0, 20, 999, 1000, 1500, 1999, 2000, 2999, 3100};
  int sent = 0;
  for (const std::int64_t t : ticks_ms) {
    n.watchdog(t0 + t * kMs);
    const bool due = t == 0 || t == 1000 || t == 2000 || t == 3100;  // the first call, then every >= 1 s
    const std::optional<std::string> got = systemd.next(due ? 1000 : 0);
    EXPECT_EQ(got.has_value(), due) << "at " << t << " ms";
    if (got) {
      EXPECT_EQ(*got, "WATCHDOG=1");
      ++sent;
    }
  }
  EXPECT_EQ(sent, 4);
  EXPECT_EQ(n.sent(), 4u);
}

TEST(SdNotify, TheWatchdogIsOffWithoutWatchdogUsecOrWhenWatchdogPidNamesAnotherProcess) {
  NotifyEnv env;
  const std::string name = "@servoloop-test-wdpid-" + std::to_string(::getpid());
  Receiver systemd(name);
  ASSERT_TRUE(systemd.bound());
  env.set("NOTIFY_SOCKET", name);
  {
    SdNotify n;
    n.watchdog(0);
    EXPECT_EQ(n.watchdog_timeout_ns(), 0);
  }
  for (const char* bad : {"0", "-5", "1s", ""}) {
    env.set("WATCHDOG_USEC", bad);
    EXPECT_EQ(SdNotify().watchdog_timeout_ns(), 0) << "WATCHDOG_USEC=" << bad;
  }
  env.set("WATCHDOG_USEC", "1000000");
  env.set("WATCHDOG_PID", std::to_string(::getpid() + 1));
  {
    SdNotify n;
    n.watchdog(0);
    EXPECT_EQ(n.watchdog_timeout_ns(), 0) << "the watchdog is another process's";
  }
  EXPECT_EQ(systemd.drain(), 0);
  env.set("WATCHDOG_PID", std::to_string(::getpid()));
  SdNotify mine;
  mine.watchdog(0);
  EXPECT_EQ(systemd.next(), "WATCHDOG=1");
}

TEST(SdNotify, AnUnreachableOrMalformedSocketIsACountedErrorNotAFailure) {
  NotifyEnv env;
  const fs::path dir = scratch_dir();
  for (const std::string& address : {(dir / "nobody-listens.sock").string(), std::string("relative.sock"),
                                    std::string("@"), "/" + std::string(200, 'x')}) {
    env.set("NOTIFY_SOCKET", address);
    SdNotify n;
    EXPECT_TRUE(n.enabled());
    n.ready("running");
    n.stopping();
    EXPECT_EQ(n.sent(), 0u) << address;
    EXPECT_EQ(n.errors(), 2u) << address;
  }
  fs::remove_all(dir);
}

TEST(SdNotify, AReceiverThatDoesNotReadNeverBlocksTheSender) {
  NotifyEnv env;
  const std::string name = "@servoloop-test-full-" + std::to_string(::getpid());
  Receiver systemd(name);  // never read until the end: its queue fills
  ASSERT_TRUE(systemd.bound());
  env.set("NOTIFY_SOCKET", name);
  SdNotify n;
  constexpr int kSends = 5000;
  for (int i = 0; i < kSends; ++i) n.status("queue filler");
  EXPECT_GT(n.errors(), 0u) << "a full queue is refused (EAGAIN), not waited for";
  EXPECT_EQ(n.sent() + n.errors(), static_cast<std::uint64_t>(kSends));
  EXPECT_EQ(systemd.drain(), static_cast<int>(n.sent()));
}

}  // namespace
