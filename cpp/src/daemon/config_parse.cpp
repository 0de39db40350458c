// TOML -> Config: every key checked against the schema in config_schema.cpp, every problem
// collected (position, key path, what was found, what is accepted) and thrown once at the end.
#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstring>
#include <fstream>
#include <sstream>
#include <utility>

#include "daemon/config_reader.hpp"
#include "servoloop/core/error.hpp"
#include "servoloop/daemon/config.hpp"
#include "servoloop/dynamics/model.hpp"
#include "servoloop/lti/place.hpp"
#include "servoloop/lti/riccati.hpp"
#include "servoloop/rt/telemetry.hpp"

namespace servoloop::daemon {
namespace detail {
namespace {

constexpr std::size_t kMaxSocketPath = 107;  // sizeof(sockaddr_un::sun_path) - 1 (the NUL)
constexpr std::uint32_t kMaxMode = 0777;

// --- sections --------------------------------------------------------------------------------

LoopConfig read_loop(const TableReader& r) {
  LoopConfig c;
  r.read("rate_hz", c.rate_hz);
  r.read("priority", c.priority);
  r.read("cpu", c.cpu);
  r.read("lock_memory", c.lock_memory);
  r.read("watchdog_cycles", c.watchdog_cycles);
  r.read("overrun_limit", c.overrun_limit);
  r.read("tx_blocked_cycles", c.tx_blocked_cycles);
  return c;
}

std::optional<std::uint32_t> parse_mode(std::string_view text) {
  constexpr std::size_t kMinDigits = 3;
  constexpr std::size_t kMaxDigits = 4;
  if (text.size() < kMinDigits || text.size() > kMaxDigits) return std::nullopt;
  std::uint32_t mode = 0;
  const auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), mode, 8);
  if (ec != std::errc() || end != text.data() + text.size() || mode > kMaxMode) return std::nullopt;
  return mode;
}

void read_mode(const TableReader& r, std::uint32_t& out) {
  const toml::node* node = r.find("mode");
  if (node == nullptr) return;
  const auto* s = node->as_string();
  const std::optional<std::uint32_t> mode = s != nullptr ? parse_mode(s->get()) : std::nullopt;
  if (mode) {
    out = *mode;
  } else {
    // A bare 660 is a decimal integer in TOML (01224 octal): a silent wrong mode, so say so.
    r.reject("mode", *node, node->is_integer() ? "write the mode as a quoted octal string" : "");
  }
}

// Empty when a socket can bind to `path`, else what is wrong with it.
std::string socket_path_problem(const std::filesystem::path& path) {
  const std::size_t length = path.native().size();
  if (length <= kMaxSocketPath) return {};
  return std::to_string(length) + " bytes: " + quote(path.native());
}

SocketConfig read_socket(Context& ctx, const toml::table* table) {
  SocketConfig c;
  std::string path;
  if (table != nullptr) {
    const TableReader r(ctx, *table, "socket", table_spec("socket"));
    if (r.read("path", path)) {
      c.path = ctx.resolve(path);
      const std::string problem = socket_path_problem(c.path);
      if (!problem.empty()) r.reject("path", *r.find("path"), problem);
    }
    read_mode(r, c.mode);
  }
  const std::string problem = socket_path_problem(c.path);
  if (path.empty() && !problem.empty()) {
    ctx.diag.error({}, "socket.path", "the default socket path is too long (" + problem +
                                          "); set socket.path or a shorter $SERVOLOOP_RUNTIME_DIR");
  }
  return c;
}

TelemetryConfig read_telemetry(const TableReader& r) {
  TelemetryConfig c;
  std::string csv;
  if (r.read("csv", csv)) c.csv = r.ctx().resolve(csv);
  r.read("ring_capacity", c.ring_capacity);
  r.read("decimation", c.decimation);
  return c;
}

BusConfig read_bus(std::string name, const TableReader& r) {
  BusConfig b;
  b.name = std::move(name);
  if (r.read("interface", b.interface)) {
    // Two Bus objects on one interface would each see every frame and answer twice.
    const auto [it, fresh] = r.ctx().interface_owner.emplace(b.interface, b.name);
    if (!fresh) r.reject("interface", *r.find("interface"), "already used by bus " + quote(it->second));
  }
  r.read("fd", b.fd);
  r.read("sync", b.sync);
  return b;
}

void read_bus_ref(const TableReader& r, JointConfig& j) {
  if (!r.read("bus", j.bus)) return;
  Context& ctx = r.ctx();
  if (std::find(ctx.bus_names.begin(), ctx.bus_names.end(), j.bus) != ctx.bus_names.end()) {
    ctx.used_buses.insert(j.bus);
    return;
  }
  std::string note;
  if (ctx.bus_names.empty()) {
    note = "no bus is defined: add a [buses.<name>] table";
  } else {
    const std::vector<std::string_view> names(ctx.bus_names.begin(), ctx.bus_names.end());
    note = join_notes({did_you_mean(j.bus, names), "defined buses: " + join_list(names, false)});
  }
  r.reject("bus", *r.find("bus"), note);
  j.bus.clear();
}

bool read_node_id(const TableReader& r, JointConfig& j) {
  if (!r.read("node_id", j.node_id)) return false;
  if (j.bus.empty()) return true;
  const toml::node& node = *r.find("node_id");
  const auto [it, fresh] = r.ctx().node_uses.try_emplace({j.bus, j.node_id}, NodeUse{j.name, node.source()});
  if (fresh) return true;
  const NodeUse& first = it->second;
  r.reject("node_id", node,
           "already used on bus " + quote(j.bus) + " by joint " + quote(first.joint) + " (line " +
               std::to_string(first.at.begin.line) + ")");
  return true;
}

// The node id range each protocol allows (the schema allows their union).
void check_node_range(const TableReader& r, const JointConfig& j) {
  const std::uint32_t lo = j.protocol == Protocol::kOdrive ? 0 : 1;
  const std::uint32_t hi = j.protocol == Protocol::kOdrive ? 62 : 127;  // odrive: 63 is broadcast
  if (j.node_id >= lo && j.node_id <= hi) return;
  r.reject("node_id", *r.find("node_id"),
           std::string(to_string(j.protocol)) + " node ids are " + std::to_string(lo) + ".." + std::to_string(hi));
}

DriveConfig read_drive(const TableReader& r) {
  DriveConfig d;
  r.read("gear_ratio", d.gear_ratio);
  r.read("increments_per_rev", d.increments_per_rev);
  r.read("rated_torque", d.rated_torque);
  r.read("heartbeat_ms", d.heartbeat_ms);
  return d;
}

void read_model(const TableReader& r, JointConfig& j, bool protocol_ok) {
  if (protocol_ok && j.protocol == Protocol::kMit && r.find("model", false) == nullptr) {
    r.ctx().diag.error(r.where(), r.key_path("model"),
                       "required for protocol \"mit\"; expected " + describe(r.spec("model").rule));
  }
  if (!r.read("model", j.model) || !protocol_ok || !r.ctx().options.known_models) return;
  const std::vector<std::string> known = r.ctx().options.known_models(j.protocol);
  if (known.empty() || std::find(known.begin(), known.end(), j.model) != known.end()) return;
  const std::vector<std::string_view> names(known.begin(), known.end());
  r.reject("model", *r.find("model"),
           join_notes({"unknown model for protocol " + std::string(to_string(j.protocol)),
                       did_you_mean(j.model, names), "known models: " + join_list(names, false)}));
}

bool read_position_limits(const TableReader& r, JointConfig& j) {
  const toml::node* node = r.find("position_limits");
  if (node == nullptr) return true;
  const auto* array = node->as_array();
  if (array != nullptr && array->size() == 2) {
    const std::optional<double> lo = as_number(*array->get(0));
    const std::optional<double> hi = as_number(*array->get(1));
    if (lo && hi && std::isfinite(*lo) && std::isfinite(*hi) && *lo < *hi) {
      j.position_min_rad = *lo;
      j.position_max_rad = *hi;
      return true;
    }
  }
  r.reject("position_limits", *node);
  return false;
}

void read_initial_setpoint(const TableReader& r, JointConfig& j, bool limits_ok) {
  const toml::node* node = r.find("initial_setpoint");
  if (node == nullptr) return;
  constexpr std::string_view kHold = "hold";
  if (const auto* s = node->as_string(); s != nullptr && s->get() == kHold) return;
  const std::optional<double> value = as_number(*node);
  if (value && std::isfinite(*value)) {
    if (!limits_ok || (*value >= j.position_min_rad && *value <= j.position_max_rad)) {
      j.initial_setpoint_rad = *value;
      return;
    }
    r.reject("initial_setpoint", *node,
             "position_limits are [" + format_float(j.position_min_rad) + ", " +
                 format_float(j.position_max_rad) + "]");
    return;
  }
  const auto* s = node->as_string();
  const std::array<std::string_view, 1> hold{kHold};
  r.reject("initial_setpoint", *node, s != nullptr ? did_you_mean(s->get(), hold) : "");
}

void warn_about_pid(const TableReader& r, const PidConfig& p) {
  if (p.tt > 0.0 && p.anti_windup != AntiWindup::kBackCalculation) {
    r.warn("tt", "has no effect unless anti_windup = \"back_calculation\"");
  }
  if (p.derivative == DerivativeMode::kFiltered && p.tf == 0.0 && p.kd > 0.0) {
    r.warn("derivative", "position is differentiated without a filter (tf = 0): kd amplifies "
                         "encoder noise by kd * rate_hz");
  }
  if (r.find("derivative_window") != nullptr && p.derivative != DerivativeMode::kMovingAverage) {
    r.warn("derivative_window", "has no effect unless derivative = \"moving_average\"");
  }
}

PidConfig read_pid(const TableReader& r) {
  PidConfig p;
  r.read("kp", p.kp);
  r.read("ki", p.ki);
  r.read("kd", p.kd);
  r.read("tf", p.tf);
  r.read_choice("derivative", p.derivative);
  r.read_choice("anti_windup", p.anti_windup);
  r.read("tt", p.tt);
  r.read("integral_limit", p.integral_limit);
  r.read("b", p.b);
  r.read("c", p.c);
  r.read("derivative_window", p.derivative_window);
  r.read("torque_rate_limit", p.torque_rate_limit);
  r.read("deadband", p.deadband);
  r.read("continuous", p.continuous);
  warn_about_pid(r, p);
  return p;
}

// Keys of the state-feedback table each type needs; the others have no effect.
struct FeedbackKeys {
  ControllerType type;
  std::array<std::string_view, 4> needs;
};
constexpr std::array kFeedbackKeys{
    FeedbackKeys{ControllerType::kStateFeedback, {"gain", "", "", ""}},
    FeedbackKeys{ControllerType::kLqr, {"a", "b", "q", "r"}},
    FeedbackKeys{ControllerType::kPlace, {"a", "b", "poles", ""}},
};

// Reports a missing key the type needs; warns about given keys it ignores. True when all present.
bool check_feedback_keys(const TableReader& r, ControllerType type) {
  const auto& needs = std::find_if(kFeedbackKeys.begin(), kFeedbackKeys.end(),
                                   [&](const FeedbackKeys& k) { return k.type == type; })->needs;
  bool complete = true;
  for (const std::string_view key : {"gain", "a", "b", "q", "r", "poles"}) {
    const bool needed = std::find(needs.begin(), needs.end(), key) != needs.end();
    const bool given = r.find(key, false) != nullptr;
    if (needed && !given) {
      r.ctx().diag.error(r.where(), r.key_path(key),
                         "required for type " + quote(to_string(type)) + "; expected " + describe(r.spec(key).rule));
      complete = false;
    } else if (!needed && given) {
      r.warn(key, "has no effect for type " + quote(to_string(type)));
    }
  }
  return complete;
}

// lqr / place: K from the model now, so an impossible design is a config error, not a fault.
void design_gain(const TableReader& r, StateFeedbackConfig& f, ControllerType type) {
  try {
    if (type == ControllerType::kLqr) {
      f.gain = lti::lqr(f.a, f.b, f.q, f.r).K;
    } else {
      lti::ComplexVector poles(static_cast<Eigen::Index>(f.poles.size()));
      for (std::size_t i = 0; i < f.poles.size(); ++i) poles(static_cast<Eigen::Index>(i)) = f.poles[i];
      f.gain = lti::place(f.a, f.b, poles);
    }
  } catch (const Error& e) {
    r.ctx().diag.error(r.where(), r.key_path("type"),
                       std::string(to_string(type)) + " design failed: " + e.what());
  }
}

StateFeedbackConfig read_state_feedback(const TableReader& r, ControllerType type, Eigen::Index n) {
  StateFeedbackConfig f;
  if (!check_feedback_keys(r, type)) return f;
  bool ok = true;
  if (type == ControllerType::kStateFeedback) {
    r.read_matrix("gain", n, 2 * n, f.gain);
    return f;
  }
  ok = r.read_matrix("a", 2 * n, 2 * n, f.a) && ok;
  ok = r.read_matrix("b", 2 * n, n, f.b) && ok;
  if (type == ControllerType::kLqr) {
    ok = r.read_matrix("q", 2 * n, 2 * n, f.q) && ok;
    ok = r.read_matrix("r", n, n, f.r) && ok;
  } else {
    ok = r.read_poles("poles", static_cast<std::size_t>(2 * n), f.poles) && ok;
  }
  if (ok) design_gain(r, f, type);
  return f;
}

bool is_dynamics(ControllerType type) {
  return type == ControllerType::kComputedTorque || type == ControllerType::kGravityPd;
}

// The URDF must load and its moving joints be the controller's joints, in order.
void check_urdf(const TableReader& r, const DynamicsControllerConfig& d, const std::vector<std::string>& names) {
  std::vector<std::string> urdf_joints;
  try {
    urdf_joints = dynamics::Model::from_urdf_file(d.urdf.string()).joint_names();
  } catch (const Error& e) {
    r.ctx().diag.error(r.find("urdf")->source(), r.key_path("urdf"), e.what());
    return;
  }
  const std::vector<std::string>& wanted = d.urdf_joints.empty() ? names : d.urdf_joints;
  if (urdf_joints == wanted) return;
  std::vector<std::string_view> have(urdf_joints.begin(), urdf_joints.end());
  std::vector<std::string_view> want(wanted.begin(), wanted.end());
  r.ctx().diag.error(r.find("urdf")->source(), r.key_path("urdf"),
                     "the URDF's moving joints are " + join_list(have, true) + " but the controller's joints are " +
                         join_list(want, true) + "; list them in the URDF's order (or map them with urdf_joints)");
}

DynamicsControllerConfig read_dynamics(const TableReader& r, const std::vector<std::string>& names) {
  DynamicsControllerConfig d;
  const std::size_t n = names.size();
  std::string urdf;
  const bool have_urdf = r.read("urdf", urdf);
  if (have_urdf) d.urdf = r.ctx().resolve(urdf);
  r.read_numbers("kp", n, d.kp);
  r.read_numbers("kd", n, d.kd);
  r.read_numbers("gravity", 3, d.gravity);
  if (r.read_names("urdf_joints", d.urdf_joints) && d.urdf_joints.size() != n) {
    r.reject("urdf_joints", *r.find("urdf_joints"), std::to_string(n) + " names, one per joint");
    d.urdf_joints.clear();
  }
  if (have_urdf && !names.empty()) check_urdf(r, d, names);
  return d;
}

// The controller type written in the table, if it names one (the table's keys depend on it).
std::optional<ControllerType> peek_type(const toml::table& t) {
  const auto* type = t.get_as<std::string>("type");
  if (type == nullptr) return std::nullopt;
  const auto it = std::find(kControllerTypeNames.begin(), kControllerTypeNames.end(), type->get());
  if (it == kControllerTypeNames.end()) return std::nullopt;
  return static_cast<ControllerType>(it - kControllerTypeNames.begin());
}

/// The controller table of a joint (one name, pid allowed) or a group of joints.
ControllerConfig read_controller(const TableReader& parent, const toml::table& t, const std::vector<std::string>& names,
                                 bool allow_pid) {
  const auto n = static_cast<Eigen::Index>(std::max<std::size_t>(names.size(), 1));
  const ControllerType peeked = peek_type(t).value_or(ControllerType::kPid);
  const bool pid = peeked == ControllerType::kPid;
  const std::string_view spec = pid ? "joints.<name>.controller" : is_dynamics(peeked) ? "<dynamics controller>" : "<controller>";
  const TableReader r(parent.ctx(), t, parent.key_path("controller"), table_spec(spec));
  ControllerConfig c;
  r.read_choice("type", c.type);
  if (is_dynamics(peeked)) {
    c.dynamics = read_dynamics(r, names);
  } else if (pid) {
    if (!allow_pid && r.find("type", false) != nullptr) {
      r.reject("type", *r.find("type"), "a group's controller is \"state_feedback\", \"lqr\", \"place\", \"computed_torque\" or \"gravity_pd\"");
    }
    c.pid = read_pid(r);
  } else {
    c.state_feedback = read_state_feedback(r, c.type, n);
  }
  return c;
}

ObserverConfig read_observer(const TableReader& r) {
  ObserverConfig o;
  r.read_choice("type", o.type);
  const bool has_alpha = r.read("alpha", o.alpha);
  const bool has_beta = r.read("beta", o.beta);
  r.read("accel_std", o.accel_std);
  r.read("resolution", o.resolution);
  if (o.type == ObserverType::kKalman) {
    if (r.find("alpha", false) != nullptr) r.warn("alpha", "has no effect for type \"kalman\"");
    if (r.find("beta", false) != nullptr) r.warn("beta", "has no effect for type \"kalman\"");
  } else if (has_alpha != has_beta) {
    const std::string_view missing = has_alpha ? "beta" : "alpha";
    r.ctx().diag.error(r.where(), r.key_path(missing),
                       "alpha and beta are given together (or neither, to derive them from accel_std and resolution)");
  } else if (has_alpha && (o.alpha <= 0.0 || o.beta <= 0.0 || o.beta >= 4.0 - 2.0 * o.alpha)) {
    // Jury's test of the alpha-beta error dynamics: stable iff 0 < alpha, 0 < beta < 4 - 2 alpha.
    r.ctx().diag.error(r.where(), r.key_path("beta"),
                       "alpha = " + format_float(o.alpha) + ", beta = " + format_float(o.beta) +
                           " is an unstable tracker (stable when 0 < alpha and 0 < beta < 4 - 2 alpha)");
  }
  return o;
}

TrajectoryConfig read_trajectory(const TableReader& r, const JointConfig& j) {
  TrajectoryConfig t;
  r.read("max_velocity", t.max_velocity);
  r.read("max_acceleration", t.max_acceleration);
  r.read("max_jerk", t.max_jerk);
  if (t.max_velocity > j.velocity_limit_rad_s) {
    r.warn("max_velocity", "above the joint's velocity_limit (" + format_float(j.velocity_limit_rad_s) +
                               " rad/s): a joint that follows the setpoint trips the supervisor");
  }
  return t;
}

JointConfig read_joint(std::string name, const TableReader& r) {
  JointConfig j;
  j.name = std::move(name);
  read_bus_ref(r, j);
  const bool protocol_ok = r.read_choice("protocol", j.protocol);
  if (read_node_id(r, j) && protocol_ok) check_node_range(r, j);
  read_model(r, j, protocol_ok);
  if (const toml::table* t = r.read_table("drive", false)) {
    j.drive = read_drive(TableReader(r.ctx(), *t, r.key_path("drive"), table_spec("joints.<name>.drive")));
    if (protocol_ok && j.protocol == Protocol::kMit) r.warn("drive", "has no effect for protocol \"mit\"");
  }
  const bool limits_ok = read_position_limits(r, j);
  r.read("velocity_limit", j.velocity_limit_rad_s);
  r.read("torque_limit", j.torque_limit_nm);
  read_initial_setpoint(r, j, limits_ok);
  // Required unless a group runs the joint: read_groups() checks that once groups are known.
  if (const toml::table* t = r.read_table("controller", false)) j.controller = read_controller(r, *t, {j.name}, true);
  if (const toml::table* t = r.read_table("trajectory", false)) {
    j.trajectory = read_trajectory(TableReader(r.ctx(), *t, r.key_path("trajectory"),
                                               table_spec("joints.<name>.trajectory")),
                                   j);
  }
  if (const toml::table* t = r.read_table("observer", false)) {
    j.observer = read_observer(TableReader(r.ctx(), *t, r.key_path("observer"), table_spec("joints.<name>.observer")));
  }
  return j;
}

void read_buses(const TableReader& root, Config& config) {
  Context& ctx = root.ctx();
  // Every name counts as defined, so a broken bus table does not also break its joints.
  if (const toml::node* buses = root.find("buses"); buses != nullptr && buses->is_table()) {
    for (auto&& [name, node] : *buses->as_table()) ctx.bus_names.emplace_back(name.str());
  }
  root.for_each_named("buses", table_spec("buses.<name>"),
                      [&](std::string name, const Region& at, const TableReader& r) {
                        ctx.bus_at.emplace(name, at);
                        config.buses.push_back(read_bus(std::move(name), r));
                      });
}

/// Where each joint was defined and whether it has its own controller table.
struct JointSite {
  Region at;
  bool has_controller = false;
};

void read_joints(const TableReader& root, Config& config, std::vector<JointSite>& sites) {
  Context& ctx = root.ctx();
  Region overflow_at{};
  root.for_each_named("joints", table_spec("joints.<name>"),
                      [&](std::string name, const Region& at, const TableReader& r) {
                        if (config.joints.size() == kMaxJoints) overflow_at = at;
                        config.joints.push_back(read_joint(std::move(name), r));
                        sites.push_back({r.where(), r.find("controller", false) != nullptr});
                      });
  if (config.joints.size() > kMaxJoints) {
    ctx.diag.error(overflow_at, "joints",
                   "expected at most " + std::to_string(kMaxJoints) +
                       " joints (the telemetry record's capacity), found " +
                       std::to_string(config.joints.size()));
  }
  if (config.joints.empty()) {
    const toml::node* joints = root.find("joints", false);
    if (joints == nullptr || (joints->is_table() && joints->as_table()->empty())) {
      ctx.diag.error(joints != nullptr ? joints->source() : root.where(), "joints",
                     "expected at least one [joints.<name>] table, found none");
    }
  }
  for (const BusConfig& bus : config.buses) {
    if (!ctx.used_buses.contains(bus.name)) {
      ctx.diag.warning(ctx.bus_at.at(bus.name), join_path("buses", bus.name), "no joint uses this bus");
    }
  }
}

GroupConfig read_group(std::string name, const TableReader& r, Config& config, const std::vector<JointSite>& sites) {
  GroupConfig g;
  g.name = std::move(name);
  std::vector<std::string_view> known;
  for (const JointConfig& j : config.joints) known.push_back(j.name);
  if (r.read_names("joints", g.joints)) {
    for (const std::string& member : g.joints) {
      const auto it = std::find(known.begin(), known.end(), member);
      if (it == known.end()) {
        r.reject("joints", *r.find("joints"),
                 join_notes({"no joint " + quote(member), did_you_mean(member, known),
                             "defined joints: " + join_list(known, false)}));
        continue;
      }
      const auto index = static_cast<std::size_t>(it - known.begin());
      JointConfig& joint = config.joints[index];
      if (!joint.group.empty()) {
        r.reject("joints", *r.find("joints"), "joint " + quote(member) + " is already in group " + quote(joint.group));
        continue;
      }
      if (sites[index].has_controller) {
        r.ctx().diag.error(sites[index].at, join_path(join_path("joints", member), "controller"),
                           "joint is run by group " + quote(g.name) + ": remove its own controller table");
      }
      joint.group = g.name;
      g.indices.push_back(index);
    }
  }
  if (const toml::table* t = r.read_table("controller")) {
    g.controller = read_controller(r, *t, g.joints, false);
  }
  return g;
}

void read_groups(const TableReader& root, Config& config, const std::vector<JointSite>& sites) {
  root.for_each_named("groups", table_spec("groups.<name>"), [&](std::string name, const Region&, const TableReader& r) {
    config.groups.push_back(read_group(std::move(name), r, config, sites));
  });
  for (std::size_t i = 0; i < config.joints.size(); ++i) {
    const JointConfig& j = config.joints[i];
    if (j.group.empty() && !sites[i].has_controller) {
      root.ctx().diag.error(sites[i].at, join_path(join_path("joints", j.name), "controller"),
                            "required key missing; expected a table (or list the joint in a [groups.<name>])");
    }
  }
}

Config read_document(Context& ctx, const toml::table& root_table) {
  const TableReader root(ctx, root_table, "", table_spec(""));
  Config config;
  if (const toml::table* t = root.read_table("loop")) {
    config.loop = read_loop(TableReader(ctx, *t, "loop", table_spec("loop")));
  }
  config.socket = read_socket(ctx, root.read_table("socket"));
  if (const toml::table* t = root.read_table("telemetry")) {
    config.telemetry = read_telemetry(TableReader(ctx, *t, "telemetry", table_spec("telemetry")));
  }
  read_buses(root, config);
  std::vector<JointSite> sites;
  read_joints(root, config, sites);
  read_groups(root, config, sites);
  return config;
}

}  // namespace
}  // namespace detail

Config parse_config(std::string_view toml_text, std::string_view source_name, const ParseOptions& options) {
  detail::Diagnostics diag{std::string(source_name)};
  toml::table root;
  try {
    root = toml::parse(toml_text, source_name);
  } catch (const toml::parse_error& e) {
    diag.error(e.source(), "", "TOML syntax error: " + std::string(e.description()));
    diag.throw_if_errors();
  }
  detail::Context ctx{diag, options, {}, {}, {}, {}, {}};
  Config config = detail::read_document(ctx, root);
  diag.throw_if_errors();
  config.source_path = std::filesystem::path(source_name);
  config.warnings = diag.warnings();
  return config;
}

Config load_config_file(const std::filesystem::path& path, const ParseOptions& options) {
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec)) {
    throw ConfigError(path.string() + ": cannot read config file: is a directory");
  }
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    throw ConfigError(path.string() + ": cannot read config file: " + std::strerror(errno));
  }
  std::ostringstream text;
  text << in.rdbuf();
  if (in.bad()) throw ConfigError(path.string() + ": cannot read config file: read error");
  ParseOptions resolved = options;
  if (resolved.base_dir.empty()) resolved.base_dir = std::filesystem::absolute(path).parent_path();
  return parse_config(text.str(), path.string(), resolved);
}

}  // namespace servoloop::daemon
