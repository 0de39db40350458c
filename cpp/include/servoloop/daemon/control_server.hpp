#pragma once
// The daemon's local control socket: newline-delimited JSON over a Unix domain socket, served
// by a non-real-time thread that also drains telemetry. Requests:
//   {"cmd":"status"}                                  state, joints, fault, timing, counters
//   {"cmd":"set","joint":NAME,"position":RAD[,"velocity":RAD_S,"torque_ff":NM]}
//   {"cmd":"reset"}                                   re-enable the drives and clear a latched fault;
//                                                     answers once the loop is running again, or
//                                                     which drive is not ready and why
//   {"cmd":"stop"}                                    orderly shutdown (as SIGTERM)
// Every reply is one JSON line with "ok": true|false; errors carry "error".
#include <atomic>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <string>
#include <string_view>
#include <vector>

#include "servoloop/daemon/peer_access.hpp"

namespace servoloop::daemon {

class Runtime;
class TelemetryWriter;
struct SocketConfig;

/// The server's limits; server_params() takes them from `[socket]` (docs/config.md).
struct ServerParams {
  std::filesystem::path socket_path;
  unsigned socket_mode = 0660;
  std::size_t max_request_bytes = 64 * 1024;  ///< longer lines get an error and the client is dropped
  std::size_t max_clients = 16;  ///< when full, a new client replaces the one quiet for longest
  std::size_t max_unread_bytes = 256 * 1024;  ///< replies a client leaves unread; over it, it is dropped
  std::int64_t idle_timeout_ms = 60000;       ///< a client without a request this long is closed
  std::string group{};            ///< socket.group: its members may send every request ("" = none)
  std::string read_only_group{};  ///< socket.read_only_group: its members may only send status
  double max_requests_per_s = 2000;  ///< per client, in bursts of a tenth of it; more wait unread
};

/// ServerParams from the `[socket]` table.
ServerParams server_params(const SocketConfig& socket);

/// What the server did with its clients (status "server").
struct ServerCounters {
  std::size_t clients = 0;  ///< connected now
  std::uint64_t accepted = 0;
  std::uint64_t evicted = 0;           ///< closed to make room for a new client
  std::uint64_t dropped_idle = 0;      ///< closed after idle_timeout_ms without a request
  std::uint64_t dropped_unread = 0;    ///< closed with more than max_unread_bytes of replies unread
  std::uint64_t dropped_oversize = 0;  ///< closed after a request line over max_request_bytes
  std::uint64_t refused = 0;           ///< connections whose peer may not use the socket
  std::uint64_t refused_requests = 0;  ///< requests a read-only client may not send
  std::uint64_t rate_limited = 0;      ///< times a client had requests waiting for the rate limit
};

class ControlServer {
 public:
  ControlServer(Runtime& runtime, ServerParams params);
  ~ControlServer();
  ControlServer(const ControlServer&) = delete;
  ControlServer& operator=(const ControlServer&) = delete;

  /// Serve until stop is set (or a client sends "stop", which sets stop_requested()).
  void serve(const std::atomic<bool>& stop);

  /// Handle one request line with operator access and return the reply line (no trailing
  /// newline). Public for tests; the socket's clients have the access their credentials give.
  std::string handle_request(std::string_view line) { return handle(line, nullptr); }

  bool stop_requested() const noexcept { return stop_requested_.load(); }

  /// The serving thread's counters (read them from that thread, or after serve() returned).
  const ServerCounters& counters() const noexcept { return counters_; }

  /// Called after every poll round (about every 20 ms): the daemon drains telemetry here.
  void on_tick(std::function<void()> f) { on_tick_ = std::move(f); }

  /// What one round of waiting for a reset's outcome does; by default it sleeps 2 ms and runs
  /// the on_tick function (telemetry, liveness). Lockstep tests step the loop here.
  void on_wait_round(std::function<void()> f) { wait_round_ = std::move(f); }

  /// The writer whose counters status reports under "telemetry" (null: "telemetry": null).
  /// No lock: the daemon drains it in on_tick, on this server's thread, as status reads it.
  void report_telemetry(const TelemetryWriter* writer) noexcept { telemetry_ = writer; }

 private:
  Runtime& runtime_;
  ServerParams params_;
  int listen_fd_ = -1;
  std::atomic<bool> stop_requested_{false};
  std::function<void()> on_tick_;
  std::function<void()> wait_round_;
  ServerCounters counters_;
  const TelemetryWriter* telemetry_ = nullptr;

  /// A request budget refilled at max_requests_per_s up to a burst (a token bucket).
  struct RequestBudget {
    double tokens;
    std::int64_t refilled_ns;
    bool held = false;  ///< requests are waiting for it
  };

  struct Client {
    int fd;
    PeerCredentials peer;
    Access access;
    std::string in, out;
    std::int64_t last_request_ns;  ///< monotonic time of its last request (or of its connect)
    RequestBudget budget;
  };

  AccessPolicy policy_;

  std::string handle(std::string_view line, const Client* from);  // from: null = operator
  std::string reset();  // the reply line
  void default_wait_round();
  void accept_client(std::vector<Client>& clients, std::int64_t now);
  bool serve_client(Client& c, short revents, std::int64_t now);
  bool take_request_budget(RequestBudget& b, std::int64_t now);
  int poll_timeout_ms(const std::vector<Client>& clients) const;
};

}  // namespace servoloop::daemon
