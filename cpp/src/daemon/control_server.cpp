#include "servoloop/daemon/control_server.hpp"

#include <fcntl.h>
#include <poll.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <iterator>
#include <nlohmann/json.hpp>
#include <optional>
#include <span>
#include <string_view>
#include <vector>

#include "config_text.hpp"

#include "servoloop/core/error.hpp"
#include "servoloop/core/time.hpp"
#include "servoloop/daemon/frame_tap.hpp"
#include "servoloop/daemon/instance_lock.hpp"
#include "servoloop/daemon/runtime.hpp"
#include "servoloop/daemon/telemetry_writer.hpp"
#include "servoloop/rt/supervisor.hpp"

namespace servoloop::daemon {

using nlohmann::json;

namespace {

constexpr const char* kStateNames[] = {"starting", "running", "fault", "stopping", "stopped", "recovering"};

json duration_json(const rt::DurationSummary& d) {
  auto us = [](std::int64_t ns) { return 1e-3 * static_cast<double>(ns); };
  return {{"count", d.count},         {"mean_us", d.mean_ns * 1e-3}, {"min_us", us(d.min_ns)},
          {"max_us", us(d.max_ns)},   {"p50_us", us(d.p50_ns)},      {"p99_us", us(d.p99_ns)},
          {"p999_us", us(d.p999_ns)}};
}

// A reply as one line. Text that is not UTF-8 (a message quoting a request cut mid-character)
// is replaced, never thrown at the serving thread.
std::string line_of(const json& reply) { return reply.dump(-1, ' ', false, json::error_handler_t::replace); }

json error_reply(const std::string& message) { return {{"ok", false}, {"error", message}}; }

// The CSV writer's counters (status "telemetry"); null without a writer, each path or error
// null when there is none.
json telemetry_json(const TelemetryWriter* writer) {
  if (writer == nullptr) return nullptr;
  const TelemetryFileCounters& c = writer->counters();
  auto or_null = [](const std::string& s) { return s.empty() ? json(nullptr) : json(s); };
  return {{"path", or_null(c.path.string())}, {"rotated_to", or_null(c.rotated_to.string())},
          {"records", c.records},            {"rows_written", c.rows_written},
          {"rows_lost", c.rows_lost},        {"bytes_written", c.bytes_written},
          {"write_errors", c.write_errors},  {"last_error", or_null(c.last_error)},
          {"fsyncs", c.fsyncs}};
}

constexpr const char* kPowerNames[] = {"unknown", "enabled", "disabled", "fault"};

const char* power_name(drivers::PowerState p) { return kPowerNames[static_cast<int>(p)]; }

json fault_json(const rt::Fault& f, const Config& cfg) {
  if (f.reason == rt::FaultReason::kNone) return nullptr;
  return {{"reason", std::string(rt::to_string(f.reason))},
          {"joint", f.joint >= 0 ? json(cfg.joints[static_cast<std::size_t>(f.joint)].name) : json(nullptr)},
          {"bus", f.bus >= 0 ? json(cfg.buses[static_cast<std::size_t>(f.bus)].name) : json(nullptr)},
          {"cycle", f.cycle},
          {"value", f.value}};
}

// Why each joint or bus keeps a reset from succeeding: "shoulder (mit node 1): no feedback for
// 120 cycles; bus can1: bus_off".
std::string not_ready(const rt::LoopStatus& s, const Config& cfg) {
  std::vector<std::string> why;
  for (std::size_t i = 0; i < cfg.joints.size(); ++i) {
    const rt::LoopJointStatus& j = s.joints[i];
    const JointConfig& jc = cfg.joints[i];
    const std::string who = jc.name + " (" + std::string(jc.protocol->name) + " node " + std::to_string(jc.node_id) + ")";
    if (!j.ready) why.push_back(who + ": not ready (drive reports " + power_name(j.power) + ")");
    else if (j.power == drivers::PowerState::kDisabled || j.power == drivers::PowerState::kFault) {
      why.push_back(who + ": drive reports " + power_name(j.power));
    }
    if (s.last.joints[i].feedback_age > 0) {
      why.push_back(who + ": no feedback for " + std::to_string(s.last.joints[i].feedback_age) + " cycles");
    }
  }
  for (std::size_t b = 0; b < s.bus_count && b < cfg.buses.size(); ++b) {
    const can::BusState st = s.buses[b].health.state;
    if (st == can::BusState::kBusOff || st == can::BusState::kDown) {
      why.push_back("bus " + cfg.buses[b].name + ": " + std::string(can::to_string(st)));
    } else if (s.buses[b].refused_cycles > 0) {
      why.push_back("bus " + cfg.buses[b].name + ": refusing frames for " + std::to_string(s.buses[b].refused_cycles) +
                    " cycles");
    }
  }
  std::string out;
  for (const std::string& w : why) out += (out.empty() ? "" : "; ") + w;
  return out.empty() ? "no drive reported a reason" : out;
}

// --- streaming ---------------------------------------------------------------------------------

constexpr std::uint32_t kMaxDecimation = 1'000'000;

// The clock and units of every streamed line, and what produced them (the subscribe reply's
// "header"; docs/daemon.md "Streaming"). The two clocks are read back to back, so that
// realtime_ns - monotonic_ns maps the lines' t_ns to UTC.
json stream_header(const Config& cfg) {
  const std::int64_t mono = monotonic_ns();
  const std::int64_t real = realtime_ns();
  json joints = json::array();
  for (const JointConfig& j : cfg.joints) {
    joints.push_back({{"name", j.name}, {"bus", j.bus}, {"protocol", std::string(j.protocol->name)}, {"node_id", j.node_id}});
  }
  json buses = json::array();
  for (const BusConfig& b : cfg.buses) {
    buses.push_back({{"name", b.name}, {"interface", b.interface}, {"bitrate", b.bitrate}, {"data_bitrate", b.data_bitrate}});
  }
  return {{"clock", "CLOCK_MONOTONIC"},
          {"monotonic_ns", mono},
          {"realtime_ns", real},
          {"rate_hz", cfg.loop.rate_hz},
          {"telemetry_decimation", cfg.telemetry.decimation},
          {"joints", joints},
          {"buses", buses},
          {"units", {{"t_ns", "ns"}, {"wake_latency_us", "us"}, {"compute_us", "us"}, {"setpoint", "rad"},
                     {"position", "rad"}, {"velocity", "rad/s"}, {"torque", "N m"}, {"command", "N m"},
                     {"feedback_age", "cycles"}, {"bus_load_percent", "%"}}},
          {"config", json::parse(to_json(cfg, -1))}};
}

// One telemetry record as a stream line: states and faults by name, joints by name.
std::string record_line(const rt::TelemetryRecord& r, const Config& cfg) {
  json joints = json::object();
  for (std::size_t i = 0; i < cfg.joints.size() && i < r.joint_count; ++i) {
    const rt::JointSample& j = r.joints[i];
    joints[cfg.joints[i].name] = {{"setpoint", j.setpoint_rad}, {"position", j.position_rad},
                                  {"velocity", j.velocity_rad_s}, {"torque", j.torque_nm},
                                  {"command", j.command_nm}, {"feedback_age", j.feedback_age}};
  }
  json load = json::object();
  for (std::size_t b = 0; b < cfg.buses.size() && b < r.bus_count; ++b) {
    load[cfg.buses[b].name] = r.bus_load_percent[b];
  }
  return line_of({{"kind", "record"},
                  {"cycle", r.cycle},
                  {"t_ns", r.t_ns},
                  {"wake_latency_us", 1e-3 * r.wake_latency_ns},
                  {"compute_us", 1e-3 * r.compute_ns},
                  {"state", kStateNames[static_cast<int>(r.state)]},
                  {"fault", std::string(rt::to_string(static_cast<rt::FaultReason>(r.fault)))},
                  {"joints", joints},
                  {"bus_load_percent", load}});
}

// One CAN frame as a stream line; data as lowercase hex.
std::string frame_line(const TappedFrame& t, const Config& cfg) {
  static constexpr char kHex[] = "0123456789abcdef";
  std::string data;
  for (const std::uint8_t byte : t.frame.payload()) {
    data += kHex[byte >> 4];
    data += kHex[byte & 0xF];
  }
  const can::Frame& f = t.frame;
  return line_of({{"kind", "frame"},
                  {"t_ns", t.t_ns},
                  {"bus", t.bus < cfg.buses.size() ? json(cfg.buses[t.bus].name) : json(t.bus)},
                  {"dir", t.received ? "rx" : "tx"},
                  {"id", f.id},
                  {"extended", f.extended},
                  {"rtr", f.rtr},
                  {"fd", f.fd},
                  {"brs", f.brs},
                  {"len", f.len},
                  {"data", data}});
}

int open_listener(const std::filesystem::path& path, unsigned mode, const std::optional<NamedGroup>& group) {
  sockaddr_un addr{};
  addr.sun_family = AF_UNIX;
  const std::string p = path.string();
  if (p.size() >= sizeof(addr.sun_path)) {
    throw Error("socket path too long (max " + std::to_string(sizeof(addr.sun_path) - 1) + " bytes): " + p);
  }
  std::memcpy(addr.sun_path, p.c_str(), p.size() + 1);
  make_socket_directory(path.parent_path(), group ? static_cast<int>(group->gid) : -1);
  // A stale socket from a crashed run would make bind fail. servoloopd holds the InstanceLock of
  // this path, so no live daemon serves it; anything but a socket (a file, a symlink) is left.
  struct stat st {};
  if (::lstat(p.c_str(), &st) == 0) {
    if (!S_ISSOCK(st.st_mode)) throw Error("'" + p + "' exists and is not a socket; not removing it");
    ::unlink(p.c_str());
  }
  const int fd = socket(AF_UNIX, SOCK_STREAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
  if (fd < 0) throw Error(std::string("socket(AF_UNIX): ") + std::strerror(errno));
  // The file bind creates takes the socket's mode (less the umask): set before bind, it is never
  // wider than asked; the chmod after only adds back what the umask took.
  ::fchmod(fd, static_cast<mode_t>(mode));
  if (bind(fd, reinterpret_cast<const sockaddr*>(&addr), sizeof(addr)) != 0 || listen(fd, 8) != 0) {
    const int e = errno;
    ::close(fd);
    throw Error("cannot listen on '" + p + "': " + std::strerror(e));
  }
  // The file is created with the daemon's group; with socket.group it is handed to that group
  // (the mode is already narrow, so the moment before is no wider).
  if (group && ::lchown(p.c_str(), static_cast<uid_t>(-1), group->gid) != 0) {
    const int e = errno;
    ::close(fd);
    ::unlink(p.c_str());
    throw Error("cannot give the socket '" + p + "' to socket.group '" + group->name + "': " + std::strerror(e) +
                " (the daemon must run as root or as a member of that group)");
  }
  ::chmod(p.c_str(), static_cast<mode_t>(mode));
  return fd;
}

}  // namespace

ServerParams server_params(const SocketConfig& socket) {
  ServerParams p;
  p.socket_path = socket.path;
  p.socket_mode = socket.mode;
  p.max_clients = socket.max_clients;
  p.max_unread_bytes = socket.max_unread_bytes;
  p.idle_timeout_ms = socket.idle_timeout_ms;
  p.group = socket.group;
  p.read_only_group = socket.read_only_group;
  p.max_requests_per_s = socket.max_requests_per_s;
  return p;
}

ControlServer::ControlServer(Runtime& runtime, ServerParams params)
    : runtime_(runtime), params_(std::move(params)),
      policy_(AccessPolicy::from_names(params_.group, params_.read_only_group)) {
  listen_fd_ = open_listener(params_.socket_path, params_.socket_mode, policy_.operators);
}

// Subscribers still connected get what was queued for them after serve() returned (the records of
// the stop sequence, which the daemon drains after it) and a last "end" line, within a bounded wait.
ControlServer::~ControlServer() {
  if (telemetry_ != nullptr) telemetry_->on_record(nullptr);
  publish_frames();
  runtime_.frame_tap().enable(false);
  const std::string end = line_of(json{{"kind", "end"}, {"reason", "servoloopd is stopping"}}) + "\n";
  const std::int64_t deadline = monotonic_ns() + 500'000'000;
  for (Client& c : clients_) {
    c.out += end;
    while (!c.out.empty() && monotonic_ns() < deadline) {
      const ssize_t n = ::send(c.fd, c.out.data(), c.out.size(), MSG_DONTWAIT | MSG_NOSIGNAL);
      if (n > 0) c.out.erase(0, static_cast<std::size_t>(n));
      else if (n < 0 && errno != EAGAIN && errno != EINTR) break;
      else {
        pollfd pfd{c.fd, POLLOUT, 0};
        ::poll(&pfd, 1, 20);
      }
    }
    ::close(c.fd);
  }
  if (listen_fd_ >= 0) {
    ::close(listen_fd_);
    ::unlink(params_.socket_path.c_str());
  }
}

void ControlServer::report_telemetry(TelemetryWriter* writer) {
  if (telemetry_ != nullptr) telemetry_->on_record(nullptr);
  telemetry_ = writer;
  if (telemetry_ != nullptr) telemetry_->on_record([this](const rt::TelemetryRecord& r) { publish(r); });
}

static json status_json(Runtime& runtime) {
  const rt::LoopStatus s = runtime.loop().status().load();
  const Config& cfg = runtime.config();
  json joints = json::array();
  for (std::size_t i = 0; i < cfg.joints.size(); ++i) {
    const rt::JointSample& j = s.last.joints[i];
    const rt::LoopJointStatus& d = s.joints[i];
    joints.push_back({{"name", cfg.joints[i].name},
                      {"setpoint", j.setpoint_rad},
                      {"position", j.position_rad},
                      {"velocity", j.velocity_rad_s},
                      {"torque", j.torque_nm},
                      {"command", j.command_nm},
                      {"feedback_age_cycles", j.feedback_age},
                      {"drive", {{"power", power_name(d.power)}, {"ready", d.ready}, {"disabled", d.disabled},
                                 {"foreign_frames", d.foreign_frames}}}});
  }
  const json fault = fault_json(s.fault, cfg);
  json buses = json::array();
  for (std::size_t b = 0; b < s.bus_count && b < cfg.buses.size(); ++b) {
    const rt::LoopBusStatus& bs = s.buses[b];
    buses.push_back({{"name", cfg.buses[b].name}, {"state", std::string(can::to_string(bs.health.state))},
                     {"tx_error_count", bs.health.tx_error_count}, {"rx_error_count", bs.health.rx_error_count},
                     {"error_frames", bs.health.error_frames}, {"bus_off_count", bs.health.bus_off_count},
                     {"restart_count", bs.health.restart_count}, {"reopen_count", bs.health.reopen_count},
                     {"tx_dropped", bs.tx_dropped}, {"refused_cycles", bs.refused_cycles},
                     {"sync_frames", bs.sync_frames}, {"reinits", bs.reinits}, {"reinit_pending", bs.reinit_pending},
                     {"rx_overflow", runtime.bus(b).counters().rx_overflow},
                     {"bitrate", cfg.buses[b].bitrate}, {"wire_bits", bs.wire_bits},
                     {"load_percent", bs.load_percent}, {"bits_per_s", bs.bits_per_s},
                     {"reopen_attempts", runtime.reopener(b).attempts()},
                     {"reopen_failure", runtime.reopener(b).last_failure()}});
  }
  const RealtimeReport& rtr = runtime.realtime();
  return {{"ok", true},
          {"state", kStateNames[static_cast<int>(s.last.state)]},
          {"cycle", s.last.cycle},
          {"rate_hz", cfg.loop.rate_hz},
          {"fault", fault},
          {"rt_stalled", runtime.stalled()},
          {"recoveries", s.recoveries},
          {"recovery_failures", s.recovery_failures},
          {"joints", joints},
          {"buses", buses},
          {"timing", {{"overruns", s.overruns}, {"wake_latency", duration_json(s.wake_latency)},
                      {"compute", duration_json(s.compute)}}},
          {"counters", {{"rx_frames", s.rx_frames}, {"rx_unrouted", s.rx_unrouted},
                        {"rx_malformed", s.rx_malformed}, {"tx_frames", s.tx_frames},
                        {"tx_failed", s.tx_failed}, {"missed_replies", s.missed_replies},
                        {"telemetry_dropped", s.telemetry_dropped}}},
          {"realtime", {{"sched_fifo", rtr.sched_fifo}, {"priority", rtr.priority},
                        {"memory_locked", rtr.memory_locked}, {"cpu_pinned", rtr.cpu_pinned},
                        {"notes", rtr.notes}}}};
}

namespace {

// The commands and the keys each accepts: anything else in a request is refused, so that a typo
// ("velocty") is an error rather than a silent zero.
constexpr std::string_view kCommands[] = {"status", "set", "reset", "stop", "subscribe"};
constexpr std::string_view kSetKeys[] = {"cmd", "joint", "position", "velocity", "torque_ff"};
constexpr std::string_view kSubscribeKeys[] = {"cmd", "decimation", "records", "frames"};
constexpr std::string_view kCmdOnly[] = {"cmd"};

std::span<const std::string_view> accepted_keys(std::string_view cmd) {
  if (cmd == "set") return kSetKeys;
  if (cmd == "subscribe") return kSubscribeKeys;
  return kCmdOnly;
}

std::string accepted_commands() { return "(accepted: " + detail::join_list(kCommands, false) + ")"; }

// How a wrong value reads in a message: "string \"0.1\"", "array of 1 element", "null". An array
// or object is described, not printed: printing recurses once per level, and a request line may
// nest tens of thousands deep.
std::string found(const json& v) {
  if (v.is_null()) return "null";
  if (v.is_structured()) {
    const std::size_t n = v.size();
    return std::string(v.type_name()) + " of " + std::to_string(n) + (v.is_array() ? " element" : " key") +
           (n == 1 ? "" : "s");
  }
  std::string text = v.dump();
  if (text.size() > 40) text = text.substr(0, 37) + "...";
  return std::string(v.type_name()) + " " + text;
}

// The request as an object, or the reply that refuses it. A key given twice is refused (the JSON
// parser would keep the last: {"cmd":"status","cmd":"stop"} would stop the daemon).
std::optional<json> parse_request(std::string_view line, std::string& refusal) {
  std::vector<std::vector<std::string>> keys;  // per open object, the keys seen so far
  std::string duplicate;
  const json::parser_callback_t watch = [&](int, json::parse_event_t event, json& parsed) {
    if (event == json::parse_event_t::object_start) {
      keys.emplace_back();
    } else if (event == json::parse_event_t::object_end) {
      if (!keys.empty()) keys.pop_back();
    } else if (event == json::parse_event_t::key && !keys.empty()) {
      const std::string& k = parsed.get_ref<const std::string&>();
      if (std::find(keys.back().begin(), keys.back().end(), k) != keys.back().end()) {
        if (duplicate.empty()) duplicate = k;
      } else {
        keys.back().push_back(k);
      }
    }
    return true;
  };
  json req = json::parse(line.begin(), line.end(), watch, /*allow_exceptions=*/false);
  if (req.is_discarded()) {
    // NaN, Infinity and numbers beyond double range are not JSON: they end up here too.
    refusal = "request is not valid JSON (expected one object per line, e.g. {\"cmd\":\"status\"})";
    return std::nullopt;
  }
  if (!req.is_object()) {
    refusal = "request must be a JSON object, e.g. {\"cmd\":\"status\"}";
    return std::nullopt;
  }
  if (!duplicate.empty()) {
    refusal = "duplicate key " + detail::quote(duplicate) + " (each key may appear once)";
    return std::nullopt;
  }
  return req;
}

// Empty, or why one of the request's keys is not one `cmd` accepts.
std::string unknown_key(const json& req, std::string_view cmd) {
  const std::span<const std::string_view> keys = accepted_keys(cmd);
  for (const auto& [key, value] : req.items()) {
    if (std::find(keys.begin(), keys.end(), key) != keys.end()) continue;
    const std::string_view guess = detail::closest_match(key, keys);
    return "unknown key " + detail::quote(key) + " in '" + std::string(cmd) + "'" +
           (guess.empty() ? std::string() : ": did you mean " + detail::quote(guess) + "?") +
           " (accepted: " + detail::join_list(keys, false) + ")";
  }
  return {};
}

double number_or(const json& req, const char* key, double fallback, std::string& err) {
  if (!req.contains(key)) return fallback;
  const json& v = req.at(key);
  if (!v.is_number()) {
    if (err.empty()) err = std::string("'") + key + "' must be a number, got " + found(v);
    return fallback;
  }
  return v.get<double>();
}

bool bool_or(const json& req, const char* key, bool fallback, std::string& err) {
  if (!req.contains(key)) return fallback;
  const json& v = req.at(key);
  if (!v.is_boolean()) {
    if (err.empty()) err = std::string("'") + key + "' must be true or false, got " + found(v);
    return fallback;
  }
  return v.get<bool>();
}

}  // namespace

std::string ControlServer::handle(std::string_view line, Client* from) {
  std::string refusal;
  const std::optional<json> parsed = parse_request(line, refusal);
  if (!parsed) return line_of(error_reply(refusal));
  const json& req = *parsed;
  const auto cmd_it = req.find("cmd");
  if (cmd_it == req.end()) return line_of(error_reply("missing \"cmd\" " + accepted_commands()));
  if (!cmd_it->is_string()) {
    return line_of(error_reply("\"cmd\" must be a string, got " + found(*cmd_it) + " " + accepted_commands()));
  }
  const std::string cmd = cmd_it->get<std::string>();
  if (std::find(std::begin(kCommands), std::end(kCommands), cmd) == std::end(kCommands)) {
    const std::string_view guess = detail::closest_match(cmd, kCommands);
    return line_of(error_reply("unknown cmd '" + cmd + "'" +
                       (guess.empty() ? std::string(" ") : ": did you mean " + detail::quote(guess) + "? ") +
                       accepted_commands()));
  }
  if (const std::string why = unknown_key(req, cmd); !why.empty()) return line_of(error_reply(why));
  // Read-only clients (dashboards, loggers) may look: status, and the telemetry stream.
  if (from != nullptr && from->access != Access::kOperator && cmd != "status" && cmd != "subscribe") {
    ++counters_.refused_requests;
    return line_of(error_reply(read_only_text(from->peer, policy_, cmd)));
  }
  if (cmd == "status") {
    // Counted now, not at the end of the last round: a subscribe just answered counts, and a
    // client closed earlier in this round (fd -1, erased after it) does not.
    counters_.subscribers = static_cast<std::size_t>(std::count_if(
        clients_.begin(), clients_.end(), [](const Client& c) { return c.fd >= 0 && (c.sub.records || c.sub.frames); }));
    json st = status_json(runtime_);
    st["server"] = {{"clients", counters_.clients},           {"max_clients", params_.max_clients},
                    {"accepted", counters_.accepted},         {"evicted", counters_.evicted},
                    {"dropped_idle", counters_.dropped_idle}, {"dropped_unread", counters_.dropped_unread},
                    {"dropped_oversize", counters_.dropped_oversize}, {"refused", counters_.refused},
                    {"refused_requests", counters_.refused_requests}, {"rate_limited", counters_.rate_limited},
                    {"max_requests_per_s", params_.max_requests_per_s}, {"subscribers", counters_.subscribers},
                    {"dropped_stalled", counters_.dropped_stalled}, {"stream_dropped", counters_.stream_dropped},
                    {"frames_dropped", runtime_.frame_tap().dropped()}};
    json subscribers = json::array();
    for (const Client& c : clients_) {
      if (c.fd < 0 || (!c.sub.records && !c.sub.frames)) continue;
      subscribers.push_back({{"pid", c.peer.pid}, {"uid", c.peer.uid}, {"records", c.sub.records},
                             {"frames", c.sub.frames}, {"decimation", c.sub.decimation},
                             {"records_sent", c.sub.records_sent}, {"frames_sent", c.sub.frames_sent},
                             {"dropped", c.sub.dropped}, {"queued_bytes", c.out.size()}});
    }
    st["server"]["subscriptions"] = subscribers;
    st["telemetry"] = telemetry_json(telemetry_);
    return line_of(st);
  }
  if (cmd == "set") {
    const auto joint = req.find("joint");
    if (joint == req.end()) return line_of(error_reply("'set' needs \"joint\": NAME"));
    if (!joint->is_string()) return line_of(error_reply("'joint' must be a string, got " + found(*joint)));
    if (!req.contains("position")) return line_of(error_reply("'set' needs \"position\": RAD"));
    std::string err;
    const double p = number_or(req, "position", 0.0, err);
    const double v = number_or(req, "velocity", 0.0, err);
    const double t = number_or(req, "torque_ff", 0.0, err);
    if (err.empty()) err = runtime_.set_setpoint(joint->get<std::string>(), p, v, t);
    return err.empty() ? line_of(json{{"ok", true}}) : line_of(error_reply(err));
  }
  if (cmd == "subscribe") {
    if (from == nullptr) return line_of(error_reply("'subscribe' streams to a socket client; send it over the socket"));
    Subscription asked;
    std::string err;
    asked.records = bool_or(req, "records", true, err);
    asked.frames = bool_or(req, "frames", false, err);
    if (req.contains("decimation")) {
      const json& d = req.at("decimation");
      if (!d.is_number_integer() || d.get<std::int64_t>() < 1 || d.get<std::int64_t>() > kMaxDecimation) {
        if (err.empty()) {
          err = "'decimation' must be an integer from 1 to " + std::to_string(kMaxDecimation) + ", got " + found(d);
        }
      } else {
        asked.decimation = static_cast<std::uint32_t>(d.get<std::int64_t>());
      }
    }
    if (!err.empty()) return line_of(error_reply(err));
    if (!asked.records && !asked.frames) {
      return line_of(error_reply("'subscribe' with \"records\" and \"frames\" both false would stream nothing"));
    }
    const Config& cfg = runtime_.config();
    const double per_s = cfg.loop.rate_hz / cfg.telemetry.decimation / asked.decimation;
    if (asked.records && per_s > kMaxStreamRecordsPerS) {
      const auto least = static_cast<std::uint64_t>(
          std::ceil(cfg.loop.rate_hz / cfg.telemetry.decimation / kMaxStreamRecordsPerS));
      return line_of(error_reply("decimation " + std::to_string(asked.decimation) + " streams " +
                                 detail::format_number(per_s) + " records/s (loop.rate_hz " +
                                 detail::format_number(cfg.loop.rate_hz) + " / telemetry.decimation " +
                                 std::to_string(cfg.telemetry.decimation) + "); at most " +
                                 detail::format_number(kMaxStreamRecordsPerS) + " per client: ask for decimation >= " +
                                 std::to_string(least)));
    }
    return subscribe(*from, asked);
  }
  if (cmd == "reset") return reset();
  // stop
  runtime_.request_stop();  // the control thread runs the stop sequence from its next cycle
  stop_requested_.store(true);
  return line_of(json{{"ok", true}});
}

std::string ControlServer::subscribe(Client& c, const Subscription& asked) {
  c.sub = Subscription{};
  c.sub.records = asked.records;
  c.sub.frames = asked.frames;
  c.sub.decimation = asked.decimation;
  if (c.sub.frames) runtime_.frame_tap().enable(true);
  const Config& cfg = runtime_.config();
  return line_of({{"ok", true},
                  {"subscribed", {{"records", c.sub.records}, {"frames", c.sub.frames},
                                  {"decimation", c.sub.decimation},
                                  {"records_per_s", c.sub.records ? cfg.loop.rate_hz / cfg.telemetry.decimation /
                                                                        c.sub.decimation
                                                                  : 0.0}}},
                  {"header", stream_header(cfg)}});
}

// A line for a subscriber's queue, or a drop when the queue (max_unread_bytes) has no room: the
// loop and the other clients never wait for a slow reader.
void ControlServer::enqueue(Client& c, const std::string& line, bool frame) {
  if (c.out.size() + line.size() + 1 > params_.max_unread_bytes) {
    ++c.sub.dropped;
    ++counters_.stream_dropped;
    if (c.sub.full_since_ns < 0) c.sub.full_since_ns = monotonic_ns();
    return;
  }
  c.out += line;
  c.out += '\n';
  ++(frame ? c.sub.frames_sent : c.sub.records_sent);
}

void ControlServer::publish(const rt::TelemetryRecord& record) {
  std::string line;  // formatted once, for the first subscriber that takes this record
  for (Client& c : clients_) {
    if (!c.sub.records || c.sub.offered++ % c.sub.decimation != 0) continue;
    if (line.empty()) line = record_line(record, runtime_.config());
    enqueue(c, line, false);
  }
}

// Every frame the tap holds goes to the subscribers that asked for frames; with none, the tap is
// switched off and what it still holds is discarded.
void ControlServer::publish_frames() {
  FrameTap& tap = runtime_.frame_tap();
  const bool wanted = std::any_of(clients_.begin(), clients_.end(), [](const Client& c) { return c.sub.frames; });
  if (tap.enabled() != wanted) tap.enable(wanted);
  TappedFrame f;
  while (tap.pop(f)) {
    if (!wanted) continue;
    const std::string line = frame_line(f, runtime_.config());
    for (Client& c : clients_) {
      if (c.sub.frames) enqueue(c, line, true);
    }
  }
}

// The reset runs in the control thread (ControlLoop recovery); this thread waits for its outcome,
// bounded by the recovery time, still draining telemetry and watching liveness each round.
std::string ControlServer::reset() {
  const rt::ControlLoop& loop = runtime_.loop();
  const rt::LoopStatus before = loop.status().load();
  const Config& cfg = runtime_.config();
  if (before.last.state != rt::LoopState::kFault && before.last.state != rt::LoopState::kRecovering) {
    return line_of(json{{"ok", true}, {"note", "no fault latched; nothing to reset"}});
  }
  runtime_.loop().request_reset();
  const double period_s = 1.0 / cfg.loop.rate_hz;
  // The recovery's own bound, plus the cycles until the loop takes the request, plus slack.
  const auto budget_cycles = static_cast<std::uint64_t>(std::ceil(cfg.loop.reset_timeout_ms * 1e-3 / period_s)) + 50;
  const std::int64_t wall_deadline = monotonic_ns() + static_cast<std::int64_t>(cfg.loop.reset_timeout_ms + 2000) * 1'000'000;
  for (;;) {
    wait_round_ ? wait_round_() : default_wait_round();
    const rt::LoopStatus s = loop.status().load();
    if (s.recoveries > before.recoveries) {
      return line_of(json{{"ok", true}, {"cleared", fault_json(before.fault, cfg)}, {"state", kStateNames[static_cast<int>(s.last.state)]}});
    }
    if (s.recovery_failures > before.recovery_failures) {
      return line_of(error_reply("reset failed: " + not_ready(s, cfg) + "; the fault stays (" +
                         std::string(rt::to_string(s.fault.reason)) + ") and the drives are disabled"));
    }
    if (s.last.cycle > before.last.cycle + budget_cycles || monotonic_ns() > wall_deadline || runtime_.stalled()) {
      return line_of(error_reply("reset: no outcome from the control thread (state " +
                         std::string(kStateNames[static_cast<int>(s.last.state)]) + ")"));
    }
  }
}

void ControlServer::default_wait_round() {
  ::usleep(2000);
  if (on_tick_) on_tick_();
}

namespace {

// Requests of one client handled per poll round: a client that sends faster than that waits for
// the next round, so that the others (and the stop) are not queued behind it.
constexpr int kRequestsPerRound = 8;

std::int64_t ms_to_ns(std::int64_t ms) { return ms * 1'000'000; }

// A last line for a client the server closes; best effort, it may not read it.
void say_goodbye(int fd, const std::string& why) {
  const std::string msg = line_of(error_reply(why)) + "\n";
  [[maybe_unused]] auto w = ::send(fd, msg.data(), msg.size(), MSG_DONTWAIT | MSG_NOSIGNAL);
}

// Requests one client may send at once after a quiet spell: a tenth of a second's worth.
double burst(double per_s) { return std::max(1.0, 0.1 * per_s); }

}  // namespace

void ControlServer::accept_client(std::int64_t now) {
  std::vector<Client>& clients = clients_;
  const int cfd = accept4(listen_fd_, nullptr, nullptr, SOCK_NONBLOCK | SOCK_CLOEXEC);
  if (cfd < 0) return;
  // Who is at the other end decides, whatever the socket file's mode let through; a refused
  // client takes no place in the table (and makes no one else leave).
  PeerCredentials peer;
  Access access = Access::kRefused;
  std::string refusal;
  try {
    peer = peer_credentials(cfd);
    access = access_of(peer, policy_);
    if (access == Access::kRefused) refusal = refusal_text(peer, policy_);
  } catch (const Error& e) {
    refusal = std::string("permission denied: ") + e.what();
  }
  if (access == Access::kRefused) {
    say_goodbye(cfd, refusal);
    ::close(cfd);
    ++counters_.refused;
    return;
  }
  if (clients.size() >= params_.max_clients) {
    // The table is full: the client quiet for longest makes room, so an operator can always reach
    // status and stop however many connections sit open.
    auto quiet = std::min_element(clients.begin(), clients.end(),
                                  [](const Client& a, const Client& b) { return a.last_request_ns < b.last_request_ns; });
    say_goodbye(quiet->fd, "closed: the client table is full (socket.max_clients = " +
                               std::to_string(params_.max_clients) + ") and this client was quiet for longest");
    ::close(quiet->fd);
    clients.erase(quiet);
    ++counters_.evicted;
  }
  clients.push_back({cfd, std::move(peer), access, {}, {}, now, {burst(params_.max_requests_per_s), now}});
  ++counters_.accepted;
}

// Reads what the client sent, answers up to kRequestsPerRound complete lines; false when it is
// to be closed (gone, a read error, or a line over max_request_bytes).
bool ControlServer::serve_client(Client& c, short revents, std::int64_t now) {
  if (revents & POLLIN) {
    if (c.in.find('\n') == std::string::npos) {  // a backlog of whole lines is answered first
      char buf[4096];
      const ssize_t n = ::read(c.fd, buf, sizeof(buf));
      if (n == 0 || (n < 0 && errno != EAGAIN && errno != EINTR)) return false;
      if (n > 0) c.in.append(buf, static_cast<std::size_t>(n));
    }
  } else if (revents & (POLLERR | POLLHUP | POLLNVAL)) {
    return false;
  }
  std::size_t pos;
  for (int k = 0; k < kRequestsPerRound && (pos = c.in.find('\n')) != std::string::npos; ++k) {
    if (!take_request_budget(c.budget, now)) break;  // the rest waits, and the client's writes block
    c.out += handle(std::string_view(c.in).substr(0, pos), &c) + "\n";
    c.in.erase(0, pos + 1);
    c.last_request_ns = now;
  }
  if (c.in.size() > params_.max_request_bytes && c.in.find('\n') == std::string::npos) {
    say_goodbye(c.fd, "request longer than " + std::to_string(params_.max_request_bytes) +
                          " bytes; connection closed");
    ++counters_.dropped_oversize;
    return false;
  }
  const bool subscribed = c.sub.records || c.sub.frames;
  if (!c.out.empty()) {
    const ssize_t n = ::send(c.fd, c.out.data(), c.out.size(), MSG_DONTWAIT | MSG_NOSIGNAL);
    if (n > 0) {
      c.out.erase(0, static_cast<std::size_t>(n));
      if (subscribed) {
        // A subscriber that reads is in use, however long since its one request.
        c.sub.full_since_ns = -1;
        c.last_request_ns = now;
      }
    } else if (n < 0 && errno != EAGAIN && errno != EINTR) {
      return false;
    }
  }
  if (subscribed && c.sub.full_since_ns >= 0 && now - c.sub.full_since_ns > ms_to_ns(params_.stream_stall_ms)) {
    ++counters_.dropped_stalled;
    return false;  // its queue is full: a goodbye line would not fit
  }
  if (c.out.size() > params_.max_unread_bytes) {
    // Replies it does not read would grow without bound (and the daemon with them).
    ++counters_.dropped_unread;
    return false;
  }
  if (!subscribed && now - c.last_request_ns > ms_to_ns(params_.idle_timeout_ms)) {
    say_goodbye(c.fd, "closed: no request for socket.idle_timeout_ms = " + std::to_string(params_.idle_timeout_ms) +
                          " ms");
    ++counters_.dropped_idle;
    return false;
  }
  return true;
}

// One request's worth of the client's budget, if it has it; counts the times a client is held.
bool ControlServer::take_request_budget(RequestBudget& b, std::int64_t now) {
  const double per_s = params_.max_requests_per_s;
  b.tokens = std::min(burst(per_s), b.tokens + 1e-9 * static_cast<double>(now - b.refilled_ns) * per_s);
  b.refilled_ns = now;
  if (b.tokens >= 1.0) {
    b.tokens -= 1.0;
    b.held = false;
    return true;
  }
  if (!b.held) ++counters_.rate_limited;
  b.held = true;
  return false;
}

// No wait while a client has whole requests it may send now; until the first held client's next
// request when the others have none; else a round of 20 ms (the telemetry and liveness tick).
int ControlServer::poll_timeout_ms(const std::vector<Client>& clients) const {
  constexpr int kRoundMs = 20;
  int wait = kRoundMs;
  for (const Client& c : clients) {
    if (c.in.find('\n') == std::string::npos) continue;
    if (!c.budget.held) return 0;
    const double ms = 1e3 * (1.0 - c.budget.tokens) / params_.max_requests_per_s;
    wait = std::min(wait, std::max(1, static_cast<int>(std::ceil(ms))));
  }
  return wait;
}

void ControlServer::serve(const std::atomic<bool>& stop) {
  std::vector<Client>& clients = clients_;
  std::vector<pollfd> fds;
  while (!stop.load() && !stop_requested_.load()) {
    fds.clear();
    fds.push_back({listen_fd_, POLLIN, 0});
    for (const auto& c : clients) {
      // A client with whole requests still waiting is not read from (nor woken for) until they
      // are answered: that is what makes its writes block when it sends too fast.
      const bool backlog = c.in.find('\n') != std::string::npos;
      fds.push_back({c.fd, static_cast<short>((backlog ? 0 : POLLIN) | (c.out.empty() ? 0 : POLLOUT)), 0});
    }
    if (poll(fds.data(), fds.size(), poll_timeout_ms(clients)) < 0 && errno != EINTR) break;
    const std::int64_t now = monotonic_ns();
    // Clients first, then the listener: every pollfd then still matches its client.
    for (std::size_t i = 0; i < clients.size(); ++i) {
      Client& c = clients[i];
      if (!serve_client(c, fds[i + 1].revents, now)) {
        ::close(c.fd);
        c.fd = -1;
      }
    }
    std::erase_if(clients, [](const Client& c) { return c.fd < 0; });
    if (fds[0].revents & POLLIN) accept_client(now);
    counters_.clients = clients.size();
    counters_.subscribers = static_cast<std::size_t>(
        std::count_if(clients.begin(), clients.end(), [](const Client& c) { return c.sub.records || c.sub.frames; }));
    publish_frames();
    if (on_tick_) on_tick_();
  }
  // Subscribers stay connected for what the daemon still drains after the stop (~ControlServer).
  std::erase_if(clients, [](const Client& c) {
    if (c.sub.records || c.sub.frames) return false;
    ::close(c.fd);
    return true;
  });
}

}  // namespace servoloop::daemon
