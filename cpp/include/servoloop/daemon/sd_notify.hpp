#pragma once
// systemd's notification protocol (sd_notify(3)) without libsystemd: datagrams of
// "KEY=value\n..." to the AF_UNIX socket named by NOTIFY_SOCKET. servoloopd runs as a
// Type=notify unit (share/systemd/servoloopd.service, docs/deploy.md): READY=1 once the drives
// are enabled and the control thread runs, WATCHDOG=1 while it is alive, STOPPING=1 when the
// stop begins. Every call is a non-blocking send from a thread other than the control thread; a
// failed send is counted, never fatal. Without NOTIFY_SOCKET every call does nothing.
#include <sys/socket.h>
#include <sys/un.h>

#include <cstdint>
#include <string_view>

namespace servoloop::daemon {

class SdNotify {
 public:
  /// Reads NOTIFY_SOCKET (a path, or "@name" for an abstract socket), WATCHDOG_USEC and
  /// WATCHDOG_PID (the watchdog is for another process when it names one) once, here.
  SdNotify();
  ~SdNotify();
  SdNotify(const SdNotify&) = delete;
  SdNotify& operator=(const SdNotify&) = delete;

  /// True when NOTIFY_SOCKET was set (even to an address that cannot be used: sends then fail).
  bool enabled() const noexcept { return enabled_; }
  /// The watchdog timeout systemd asked for (WATCHDOG_USEC) [ns]; 0 = no watchdog.
  std::int64_t watchdog_timeout_ns() const noexcept { return watchdog_timeout_ns_; }

  /// "READY=1", "STATUS=<status>" and "MAINPID=<this process>" in one datagram.
  void ready(std::string_view status);
  /// "STOPPING=1".
  void stopping();
  /// "STATUS=<text>" (what `systemctl status` shows; newlines become spaces).
  void status(std::string_view text);
  /// "WATCHDOG=1", at most once per half watchdog timeout (the first call sends); now_ns is
  /// CLOCK_MONOTONIC [ns]. Does nothing without a watchdog.
  void watchdog(std::int64_t now_ns);

  /// Datagrams sent whole.
  std::uint64_t sent() const noexcept { return sent_; }
  /// Datagrams that could not be sent (no such socket, refused, full, bad NOTIFY_SOCKET).
  std::uint64_t errors() const noexcept { return errors_; }

 private:
  void send(std::string_view message);

  bool enabled_ = false;
  int fd_ = -1;  // -1 with enabled_: NOTIFY_SOCKET is not a usable address, or socket() failed
  sockaddr_un addr_{};
  socklen_t addr_len_ = 0;
  std::int64_t watchdog_timeout_ns_ = 0;
  std::int64_t last_watchdog_ns_ = 0;
  bool watchdog_sent_ = false;  // last_watchdog_ns_ holds a send time
  std::uint64_t sent_ = 0;
  std::uint64_t errors_ = 0;
};

}  // namespace servoloop::daemon
