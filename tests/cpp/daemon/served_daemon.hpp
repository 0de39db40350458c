#pragma once
// The control server's test daemon: three joints on two buses (shoulder and elbow, MIT nodes 1
// and 2, on can0; cia5, CiA 402 node 5, on can1) in lockstep on simulated drives (sim_rig.hpp),
// with a ControlServer on a fresh socket path. Shared by the control server's tests, its fuzzing
// and the daemon's threads test.
#include <gtest/gtest.h>
#include <sys/socket.h>
#include <sys/time.h>
#include <sys/un.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstring>
#include <chrono>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <string_view>
#include <tuple>
#include <vector>

#include "servoloop/daemon/control_server.hpp"
#include "sim_rig.hpp"

namespace servoloop::test {

/// The [loop] keys of a lockstep run at 1 kHz.
inline constexpr std::string_view kLockstepLoop = "rate_hz = 1000\nfeedback_timeout_ms = 20\n";

/// The three joints' config; loop_keys go into [loop] (which never asks for real time).
inline std::string config_text(std::string_view loop_keys = kLockstepLoop) {
  std::string t = "\n[loop]\n" + std::string(loop_keys) + R"(priority = 0
lock_memory = false
[telemetry]
decimation = 2
[buses.can0]
interface = "vcan0"
[buses.can1]
interface = "vcan1"
)";
  for (const auto& [name, bus, protocol, node] :
       {std::tuple{"shoulder", "can0", "mit", 1}, std::tuple{"elbow", "can0", "mit", 2}, std::tuple{"cia5", "can1", "cia402", 5}}) {
    t += std::string("[joints.") + name + "]\nbus = \"" + bus + "\"\nprotocol = \"" + protocol + "\"\nnode_id = " +
         std::to_string(node) + "\n" + (std::string(protocol) == "mit" ? "model = \"AK80-6\"\n" : "") +
         "position_limits = [-3.0, 3.0]\nvelocity_limit = 20.0\ntorque_limit = 3.0\n[joints." + name +
         ".controller]\ntype = \"pid\"\nkp = 25.0\nkd = 1.2\n";
    // The simulated MIT drives' own command timeout (their default), stated: it cannot be read.
    if (std::string(protocol) == "mit") t += std::string("[joints.") + name + ".drive]\ntimeout_ms = 100\n";
  }
  return t;
}

/// The simulated drives of config_text(), each at its own position.
inline const std::vector<std::string> kSpecs = {
    "protocol=mit,bus=vcan0,id=1,model=AK80-6,load_inertia=0.01,viscous=0.05,coulomb=0.05,position=0.1",
    "protocol=mit,bus=vcan0,id=2,model=AK80-6,load_inertia=0.01,viscous=0.05,coulomb=0.05,position=-0.2",
    "protocol=cia402,bus=vcan1,id=5,load_inertia=0.01,viscous=0.05,coulomb=0.05,position=0.3",
};

/// A socket path no other test of this process uses.
inline std::filesystem::path unique_socket_path() {
  static std::atomic<int> n{0};
  return std::filesystem::temp_directory_path() /
         ("servoloop-test-" + std::to_string(::getpid()) + "-" + std::to_string(n++) + ".sock");
}

/// A daemon with its control server, enabled and run for a few cycles.
struct ServedDaemon {
  LockstepDaemon d{config_text(), kSpecs};
  daemon::ControlServer server{d.runtime, {unique_socket_path()}};

  explicit ServedDaemon(bool enable = true) {
    if (!enable) return;
    d.runtime.enable(std::chrono::milliseconds(5000));
    d.tick(100);
  }
  nlohmann::json ask(const std::string& line) { return nlohmann::json::parse(server.handle_request(line)); }
  nlohmann::json status() { return ask(R"({"cmd":"status"})"); }
};

// --- a client of the socket -----------------------------------------------------------------

/// Reads one '\n'-terminated line (without it), waiting at most the socket's receive timeout.
inline std::string read_line(int fd, std::string& buffer) {
  char chunk[4096];
  std::size_t pos;
  while ((pos = buffer.find('\n')) == std::string::npos) {
    const ssize_t n = ::read(fd, chunk, sizeof(chunk));
    if (n <= 0) return "<read failed: " + std::string(n == 0 ? "closed" : std::strerror(errno)) + ">";
    buffer.append(chunk, static_cast<std::size_t>(n));
  }
  std::string line = buffer.substr(0, pos);
  buffer.erase(0, pos + 1);
  return line;
}

/// A client of the socket at path, with a 10 s receive timeout.
inline int connect_client(const std::filesystem::path& path) {
  const int fd = ::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
  timeval tv{10, 0};
  ::setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof(tv));
  sockaddr_un addr{};
  addr.sun_family = AF_UNIX;
  std::strncpy(addr.sun_path, path.c_str(), sizeof(addr.sun_path) - 1);
  if (::connect(fd, reinterpret_cast<const sockaddr*>(&addr), sizeof(addr)) != 0) {
    ADD_FAILURE() << "connect: " << std::strerror(errno);
  }
  return fd;
}

/// Sends one request line and reads its reply (discarded JSON if it is none).
inline nlohmann::json request(int fd, std::string& buffer, const std::string& line) {
  const std::string out = line + "\n";
  EXPECT_EQ(::send(fd, out.data(), out.size(), MSG_NOSIGNAL), static_cast<ssize_t>(out.size()));
  const std::string reply = read_line(fd, buffer);
  return nlohmann::json::parse(reply, nullptr, false);
}

}  // namespace servoloop::test
