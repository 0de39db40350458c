// Who may use the control socket: the peer-credential check (AccessPolicy, and the server that
// applies it to real connections from processes of other uids and groups) and the per-client
// request rate limit. The other-uid clients are forked children that drop to uid 65534 (nobody)
// before they connect, as a hostile local user would be; those tests need root to drop.
#include <gtest/gtest.h>
#include <grp.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/time.h>
#include <sys/un.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstring>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "servoloop/core/error.hpp"
#include "servoloop/daemon/control_server.hpp"
#include "servoloop/daemon/peer_access.hpp"
#include "served_daemon.hpp"

namespace {

using namespace servoloop;
using daemon::Access;
using daemon::AccessPolicy;
using daemon::PeerCredentials;
using nlohmann::json;
using test::config_text;
using test::kSpecs;
using test::LockstepDaemon;
using test::unique_socket_path;
namespace fs = std::filesystem;

constexpr uid_t kNobody = 65534;
constexpr gid_t kNogroup = 65534;  // Debian's "nogroup"
constexpr gid_t kUsers = 100;      // Debian's "users"

// --- the policy ---------------------------------------------------------------------------

AccessPolicy policy(std::optional<daemon::NamedGroup> operators, std::optional<daemon::NamedGroup> readers) {
  AccessPolicy p;
  p.daemon_uid = 1000;
  p.operators = std::move(operators);
  p.readers = std::move(readers);
  return p;
}

TEST(SocketAccess, RootTheDaemonsUidAndSocketGroupMembersAreOperatorsReadersMayReadOthersAreRefused) {
  const AccessPolicy p = policy(daemon::NamedGroup{"robot", 500}, daemon::NamedGroup{"watchers", 600});
  EXPECT_EQ(daemon::access_of({1, 0, 0, {}}, p), Access::kOperator) << "root";
  EXPECT_EQ(daemon::access_of({1, 1000, 1000, {}}, p), Access::kOperator) << "the daemon's uid";
  EXPECT_EQ(daemon::access_of({1, 1001, 500, {}}, p), Access::kOperator) << "primary group";
  EXPECT_EQ(daemon::access_of({1, 1001, 1001, {7, 500}}, p), Access::kOperator) << "supplementary group";
  EXPECT_EQ(daemon::access_of({1, 1001, 1001, {600}}, p), Access::kReadOnly);
  EXPECT_EQ(daemon::access_of({1, 1001, 600, {500}}, p), Access::kOperator) << "the wider access wins";
  EXPECT_EQ(daemon::access_of({1, 1001, 1001, {7, 8}}, p), Access::kRefused);
  EXPECT_EQ(daemon::access_of({1, 1001, 500, {}}, policy(std::nullopt, std::nullopt)), Access::kRefused)
      << "no socket.group: a gid of 500 means nothing";
}

TEST(SocketAccess, ARefusalNamesThePeerAndWhoIsAllowed) {
  const AccessPolicy p = policy(daemon::NamedGroup{"robot", 500}, daemon::NamedGroup{"watchers", 600});
  EXPECT_EQ(daemon::refusal_text({812, 65534, 65534, {}}, p),
            "permission denied: uid 65534 (pid 812) may not use this socket; allowed are root, the daemon's uid 1000, "
            "members of socket.group 'robot', members of socket.read_only_group 'watchers' (status and subscribe only)");
  EXPECT_EQ(daemon::refusal_text({812, 65534, 65534, {}}, policy(std::nullopt, std::nullopt)),
            "permission denied: uid 65534 (pid 812) may not use this socket; allowed are root, the daemon's uid 1000");
  EXPECT_EQ(daemon::read_only_text({9, 1001, 600, {}}, p, "stop"),
            "permission denied: 'stop' needs operator access; uid 1001 (pid 9) has read-only access "
            "(socket.read_only_group 'watchers') and may only send 'status' and 'subscribe'");
}

TEST(SocketAccess, AGroupThatDoesNotExistStopsTheStartNamingTheKey) {
  LockstepDaemon d(config_text(), kSpecs);
  daemon::ServerParams p;
  p.socket_path = unique_socket_path();
  p.group = "no-such-group-here";
  try {
    daemon::ControlServer server(d.runtime, p);
    ADD_FAILURE() << "served with an unknown group";
  } catch (const Error& e) {
    EXPECT_EQ(std::string(e.what()),
              "socket.group = 'no-such-group-here': no such group on this system (create it with `groupadd "
              "no-such-group-here`, or leave socket.group out)");
  }
  EXPECT_FALSE(fs::exists(p.socket_path));
}

// --- real connections from other uids -------------------------------------------------------

// A client process with other credentials: forked before the server thread starts (so the child
// is a copy of a single-threaded process), it drops to uid/gid/groups, connects, sends `requests`
// in one write and passes back, through a pipe, everything it read until `lines` lines or the
// end of the connection.
struct ForeignClient {
  pid_t pid = -1;
  int from_child = -1;

  ForeignClient(const fs::path& socket, uid_t uid, gid_t gid, std::vector<gid_t> groups, const std::string& requests,
                int lines) {
    int p[2];
    if (::pipe(p) != 0) throw std::runtime_error("pipe");
    pid = ::fork();
    if (pid == 0) {
      ::close(p[0]);
      run(p[1], socket, uid, gid, groups, requests, lines);
    }
    ::close(p[1]);
    from_child = p[0];
  }

  [[noreturn]] static void run(int out, const fs::path& socket, uid_t uid, gid_t gid, const std::vector<gid_t>& groups,
                               const std::string& requests, int lines) {
    auto fail = [out](const char* what) {
      const std::string text = std::string("<child: ") + what + ": " + std::strerror(errno) + ">";
      [[maybe_unused]] auto w = ::write(out, text.data(), text.size());
      ::_exit(1);
    };
    if (::setgroups(groups.size(), groups.data()) != 0 || ::setgid(gid) != 0 || ::setuid(uid) != 0) fail("drop");
    const int fd = ::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
    timeval tv{10, 0};
    ::setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof(tv));
    sockaddr_un addr{};
    addr.sun_family = AF_UNIX;
    std::strncpy(addr.sun_path, socket.c_str(), sizeof(addr.sun_path) - 1);
    if (::connect(fd, reinterpret_cast<const sockaddr*>(&addr), sizeof(addr)) != 0) fail("connect");
    // A refused client may find the connection already closed when it sends (the server can
    // answer and close before this process runs again): its one line is still there to read.
    if (::send(fd, requests.data(), requests.size(), MSG_NOSIGNAL) < 0 && errno != EPIPE && errno != ECONNRESET) {
      fail("send");
    }
    char buf[8192];
    int seen = 0;
    for (;;) {
      const ssize_t n = ::read(fd, buf, sizeof(buf));
      if (n <= 0) break;
      seen += static_cast<int>(std::count(buf, buf + n, '\n'));
      [[maybe_unused]] auto w = ::write(out, buf, static_cast<std::size_t>(n));
      if (seen >= lines) break;
    }
    ::_exit(0);
  }

  /// What the child read, once it has exited.
  std::string result() {
    std::string all;
    char buf[4096];
    ssize_t n;
    while ((n = ::read(from_child, buf, sizeof(buf))) > 0) all.append(buf, static_cast<std::size_t>(n));
    ::close(from_child);
    int status = 0;
    ::waitpid(pid, &status, 0);
    EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << all;
    return all;
  }
};

std::vector<json> json_lines(const std::string& text) {
  std::vector<json> out;
  std::istringstream in(text);
  std::string line;
  while (std::getline(in, line)) out.push_back(json::parse(line, nullptr, false));
  return out;
}

// A served daemon whose clients are all connected before serve() starts (see ForeignClient).
struct AccessRig {
  LockstepDaemon d{config_text(), kSpecs};
  const fs::path path;
  std::unique_ptr<daemon::ControlServer> server;
  std::atomic<bool> stop{false};
  std::thread thread;

  explicit AccessRig(daemon::ServerParams params) : path(params.socket_path) {
    d.runtime.enable(std::chrono::milliseconds(5000));
    d.tick(10);
    server = std::make_unique<daemon::ControlServer>(d.runtime, std::move(params));
  }
  void serve() {
    thread = std::thread([this] { server->serve(stop); });
  }
  // The server's counters, read after serve() has returned.
  const daemon::ServerCounters& stop_serving() {
    stop = true;
    if (thread.joinable()) thread.join();
    return server->counters();
  }
  ~AccessRig() { stop_serving(); }
};

daemon::ServerParams params_with_mode(unsigned mode) {
  daemon::ServerParams p;
  p.socket_path = unique_socket_path();
  p.socket_mode = mode;
  return p;
}

#define REQUIRE_ROOT() \
  if (::geteuid() != 0) GTEST_SKIP() << "needs root to run a client as uid 65534"

const std::string kSetAndStop = "{\"cmd\":\"set\",\"joint\":\"elbow\",\"position\":1.5}\n{\"cmd\":\"stop\"}\n";

TEST(SocketAccess, AnotherUidIsRefusedEvenWhenTheSocketFileIsWorldWritable) {
  REQUIRE_ROOT();
  daemon::ServerParams p = params_with_mode(0666);
  p.max_clients = 1;
  AccessRig rig(p);
  const double before = rig.d.setpoint(1).position_rad;
  ForeignClient stranger(rig.path, kNobody, kNogroup, {}, kSetAndStop, 2);
  rig.serve();
  const std::vector<json> replies = json_lines(stranger.result());
  ASSERT_EQ(replies.size(), 1u) << "one line, then the connection is closed";
  EXPECT_EQ(replies[0].at("ok"), false);
  EXPECT_EQ(replies[0].at("error"), "permission denied: uid 65534 (pid " + std::to_string(stranger.pid) +
                                        ") may not use this socket; allowed are root, the daemon's uid " +
                                        std::to_string(::geteuid()));
  const daemon::ServerCounters& c = rig.stop_serving();
  EXPECT_EQ(c.refused, 1u);
  EXPECT_EQ(c.accepted, 0u) << "a refused client takes no place in the table";
  EXPECT_FALSE(rig.server->stop_requested());
  EXPECT_EQ(rig.d.setpoint(1).position_rad, before);
}

TEST(SocketAccess, MembersOfTheSocketGroupMayCommandAndTheSocketFileIsTheirs) {
  REQUIRE_ROOT();
  daemon::ServerParams p = params_with_mode(0660);
  p.group = "nogroup";
  AccessRig rig(p);
  struct stat st {};
  ASSERT_EQ(::stat(rig.path.c_str(), &st), 0);
  EXPECT_EQ(st.st_gid, kNogroup);
  EXPECT_EQ(st.st_mode & 0777, 0660u);
  // nobody, with "nogroup" only as a supplementary group: SO_PEERGROUPS carries it.
  ForeignClient member(rig.path, kNobody, kUsers, {kNogroup}, kSetAndStop, 2);
  rig.serve();
  const std::vector<json> replies = json_lines(member.result());
  ASSERT_EQ(replies.size(), 2u);
  EXPECT_EQ(replies[0], json({{"ok", true}}));
  EXPECT_EQ(replies[1], json({{"ok", true}}));
  rig.thread.join();  // the member's stop ended serve()
  EXPECT_TRUE(rig.server->stop_requested());
  EXPECT_EQ(rig.d.setpoint(1).position_rad, 1.5);
  EXPECT_EQ(rig.server->counters().refused, 0u);
}

TEST(SocketAccess, TheReadOnlyGroupMayAskForStatusAndSubscribeButNotSetResetOrStop) {
  REQUIRE_ROOT();
  daemon::ServerParams p = params_with_mode(0666);
  p.read_only_group = "users";
  AccessRig rig(p);
  const double before = rig.d.setpoint(1).position_rad;
  ForeignClient reader(rig.path, kNobody, kUsers, {},
                       "{\"cmd\":\"status\"}\n" + kSetAndStop + "{\"cmd\":\"reset\"}\n{\"cmd\":\"subscribe\"}\n", 5);
  rig.serve();
  const std::vector<json> replies = json_lines(reader.result());
  ASSERT_EQ(replies.size(), 5u);
  EXPECT_EQ(replies[4].at("ok"), true) << replies[4].dump();  // a logger may record
  EXPECT_TRUE(replies[4].contains("subscribed"));
  EXPECT_EQ(replies[0].at("ok"), true);
  EXPECT_EQ(replies[0].at("state"), "running");
  const std::string who = "uid 65534 (pid " + std::to_string(reader.pid) + ")";
  for (const auto& [reply, cmd] : {std::pair{replies[1], "set"}, std::pair{replies[2], "stop"}, std::pair{replies[3], "reset"}}) {
    EXPECT_EQ(reply.at("ok"), false);
    EXPECT_EQ(reply.at("error"), std::string("permission denied: '") + cmd + "' needs operator access; " + who +
                                     " has read-only access (socket.read_only_group 'users') and may only send 'status' and 'subscribe'");
  }
  const daemon::ServerCounters& c = rig.stop_serving();
  EXPECT_EQ(c.refused_requests, 3u);
  EXPECT_EQ(c.refused, 0u);
  EXPECT_FALSE(rig.server->stop_requested());
  EXPECT_EQ(rig.d.setpoint(1).position_rad, before);
}

// --- the request rate limit -----------------------------------------------------------------

// A client that sends 60 requests at once at a limit of 50 per second (bursts of 5) gets its
// answers over about a second, all of them; another client is answered meanwhile.
TEST(SocketAccess, RequestsOverTheRateLimitWaitAndAreAllAnsweredInOrder) {
  daemon::ServerParams p = params_with_mode(0600);
  p.max_requests_per_s = 50;
  AccessRig rig(p);
  rig.serve();
  auto read_lines = [](int fd, int lines) {
    std::string all;
    char buf[65536];
    while (std::count(all.begin(), all.end(), '\n') < lines) {
      const ssize_t n = ::read(fd, buf, sizeof(buf));
      if (n <= 0) break;
      all.append(buf, static_cast<std::size_t>(n));
    }
    return json_lines(all);
  };
  const int fast = test::connect_client(rig.path);
  std::string burst;
  for (int i = 0; i < 60; ++i) burst += "{\"cmd\":\"set\",\"joint\":\"elbow\",\"position\":" + std::to_string(0.01 * i) + "}\n";
  const auto t0 = std::chrono::steady_clock::now();
  ASSERT_EQ(::send(fast, burst.data(), burst.size(), MSG_NOSIGNAL), static_cast<ssize_t>(burst.size()));
  // Meanwhile, another client.
  const int other = test::connect_client(rig.path);
  const std::string status = "{\"cmd\":\"status\"}\n";
  ASSERT_EQ(::send(other, status.data(), status.size(), MSG_NOSIGNAL), static_cast<ssize_t>(status.size()));
  const std::vector<json> other_reply = read_lines(other, 1);
  const double other_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const std::vector<json> replies = read_lines(fast, 60);
  const double fast_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  ::close(fast);
  ::close(other);
  ASSERT_EQ(replies.size(), 60u);
  for (const json& r : replies) EXPECT_EQ(r, json({{"ok", true}}));
  EXPECT_GE(fast_s, 0.9) << "(60 - 5 burst) / 50 per s = 1.1 s; not much faster";
  ASSERT_EQ(other_reply.size(), 1u);
  EXPECT_EQ(other_reply[0].at("ok"), true);
  EXPECT_LT(other_s, fast_s) << "the other client did not wait behind the fast one";
  std::printf("60 requests at 50/s: %.2f s; another client's status after %.3f s\n", fast_s, other_s);
  const daemon::ServerCounters& c = rig.stop_serving();
  EXPECT_GE(c.rate_limited, 1u);
  EXPECT_DOUBLE_EQ(rig.d.setpoint(1).position_rad, 0.59) << "the last one is the last applied";
}

}  // namespace
