#pragma once
// The daemon's local control socket: newline-delimited JSON over a Unix domain socket, served
// by a non-real-time thread that also drains telemetry. Requests:
//   {"cmd":"status"}                                  state, joints, fault, timing, counters
//   {"cmd":"set","joint":NAME,"position":RAD[,"velocity":RAD_S,"torque_ff":NM]}
//   {"cmd":"reset"}                                   re-enable the drives and clear a latched fault;
//                                                     answers once the loop is running again, or
//                                                     which drive is not ready and why
//   {"cmd":"stop"}                                    orderly shutdown (as SIGTERM)
//   {"cmd":"subscribe"[,"decimation":N,"records":B,"frames":B]}
//                                                     a run header, then one line per telemetry
//                                                     record (every Nth) and per CAN frame the loop
//                                                     sent or received, until the client closes
// Every reply is one JSON line with "ok": true|false; errors carry "error".
#include <atomic>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <string>
#include <string_view>
#include <vector>

#include "servoloop/daemon/peer_access.hpp"
#include "servoloop/rt/telemetry.hpp"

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
  /// A subscriber whose queue (max_unread_bytes) has stayed full this long without it reading
  /// anything is closed [ms].
  std::int64_t stream_stall_ms = 2000;
};

/// Streamed telemetry records per second one subscriber may ask for (docs/daemon.md "Streaming").
inline constexpr double kMaxStreamRecordsPerS = 1000;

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
  std::size_t subscribers = 0;         ///< connected clients that subscribed
  std::uint64_t dropped_stalled = 0;   ///< subscribers closed after stream_stall_ms with a full queue
  std::uint64_t stream_dropped = 0;    ///< stream lines (records, frames) dropped from full queues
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

  /// The writer whose counters status reports under "telemetry" (null: "telemetry": null), and
  /// whose drained records go to the subscribers. No lock: the daemon drains it in on_tick, on
  /// this server's thread, as status reads it.
  void report_telemetry(TelemetryWriter* writer);

  /// Queue one telemetry record for every subscriber that takes it (serving thread; the writer's
  /// drain calls it). Never waits: a subscriber whose queue is full loses it, counted.
  void publish(const rt::TelemetryRecord& record);

 private:
  Runtime& runtime_;
  ServerParams params_;
  int listen_fd_ = -1;
  std::atomic<bool> stop_requested_{false};
  std::function<void()> on_tick_;
  std::function<void()> wait_round_;
  ServerCounters counters_;
  TelemetryWriter* telemetry_ = nullptr;

  /// A request budget refilled at max_requests_per_s up to a burst (a token bucket).
  struct RequestBudget {
    double tokens;
    std::int64_t refilled_ns;
    bool held = false;  ///< requests are waiting for it
  };

  /// What a client that sent "subscribe" is streamed, and what its queue lost.
  struct Subscription {
    bool records = false;           ///< telemetry records
    bool frames = false;            ///< CAN frames
    std::uint32_t decimation = 1;   ///< every Nth record the writer drains
    std::uint64_t offered = 0;      ///< records offered since it subscribed
    std::uint64_t records_sent = 0, frames_sent = 0;  ///< lines queued
    std::uint64_t dropped = 0;      ///< lines dropped because its queue was full
    std::int64_t full_since_ns = -1;  ///< when its queue last filled with no read since; -1 = not full
  };

  struct Client {
    int fd;
    PeerCredentials peer;
    Access access;
    std::string in, out;
    std::int64_t last_request_ns;  ///< monotonic time of its last request (or of its connect)
    RequestBudget budget;
    Subscription sub{};
  };

  AccessPolicy policy_;

  std::vector<Client> clients_;  // serve()'s table; publish() reaches the subscribers in it

  std::string handle(std::string_view line, Client* from);  // from: null = operator
  /// The reply to a valid subscribe; from it on the client is streamed what it asked for.
  std::string subscribe(Client& c, const Subscription& asked);
  void enqueue(Client& c, const std::string& line, bool frame);
  void publish_frames();
  std::string reset();  // the reply line
  void default_wait_round();
  void accept_client(std::int64_t now);
  bool serve_client(Client& c, short revents, std::int64_t now);
  bool take_request_budget(RequestBudget& b, std::int64_t now);
  int poll_timeout_ms(const std::vector<Client>& clients) const;
};

}  // namespace servoloop::daemon
