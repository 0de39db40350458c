#include "servoloop/daemon/sd_notify.hpp"

#include <unistd.h>

#include <cstddef>
#include <cstdlib>
#include <optional>
#include <string>

#include "servoloop/core/parse_number.hpp"

namespace servoloop::daemon {

namespace {

std::string_view env(const char* name) {
  const char* v = std::getenv(name);
  return v != nullptr ? std::string_view(v) : std::string_view();
}

// The watchdog timeout for this process [ns], or 0: WATCHDOG_USEC as a positive number of
// microseconds, and WATCHDOG_PID (when set) naming this process, as sd_watchdog_enabled(3) reads them.
std::int64_t watchdog_timeout_from_env() {
  const std::optional<long long> usec = parse_integer(env("WATCHDOG_USEC"));
  if (!usec || *usec <= 0 || *usec > INT64_MAX / 1000) return 0;
  const std::string_view pid_text = env("WATCHDOG_PID");
  if (!pid_text.empty() && parse_integer(pid_text) != static_cast<long long>(::getpid())) return 0;
  return *usec * 1000;
}

// A value on one line: a newline inside it would start another assignment.
std::string one_line(std::string_view text) {
  std::string s(text);
  for (char& c : s) {
    if (c == '\n') c = ' ';
  }
  return s;
}

}  // namespace

SdNotify::SdNotify() {
  const std::string_view socket = env("NOTIFY_SOCKET");
  if (socket.empty()) return;
  enabled_ = true;
  watchdog_timeout_ns_ = watchdog_timeout_from_env();
  // sd_notify(3) accepts an absolute path or '@' for the abstract namespace (a leading NUL).
  if ((socket[0] != '/' && socket[0] != '@') || socket.size() < 2 || socket.size() >= sizeof(addr_.sun_path)) return;
  addr_.sun_family = AF_UNIX;
  socket.copy(addr_.sun_path, socket.size());
  if (socket[0] == '@') addr_.sun_path[0] = '\0';
  addr_len_ = static_cast<socklen_t>(offsetof(sockaddr_un, sun_path) + socket.size());
  fd_ = ::socket(AF_UNIX, SOCK_DGRAM | SOCK_CLOEXEC | SOCK_NONBLOCK, 0);
}

SdNotify::~SdNotify() {
  if (fd_ >= 0) ::close(fd_);
}

void SdNotify::ready(std::string_view status_text) {
  send("READY=1\nSTATUS=" + one_line(status_text) + "\nMAINPID=" + std::to_string(::getpid()));
}

void SdNotify::stopping() { send("STOPPING=1"); }

void SdNotify::status(std::string_view text) { send("STATUS=" + one_line(text)); }

void SdNotify::watchdog(std::int64_t now_ns) {
  if (!enabled_ || watchdog_timeout_ns_ == 0) return;
  if (watchdog_sent_ && now_ns - last_watchdog_ns_ < watchdog_timeout_ns_ / 2) return;
  // The time of the attempt, not of a success: a socket that refuses is not retried every tick.
  last_watchdog_ns_ = now_ns;
  watchdog_sent_ = true;
  send("WATCHDOG=1");
}

void SdNotify::send(std::string_view message) {
  if (!enabled_) return;
  if (fd_ < 0) {
    ++errors_;
    return;
  }
  const ssize_t n = ::sendto(fd_, message.data(), message.size(), MSG_NOSIGNAL | MSG_DONTWAIT,
                             reinterpret_cast<const sockaddr*>(&addr_), addr_len_);
  if (n == static_cast<ssize_t>(message.size())) ++sent_;
  else ++errors_;
}

}  // namespace servoloop::daemon
