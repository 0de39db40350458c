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

#include "daemon/config_visitors.hpp"
#include "daemon/controllers.hpp"
#include "daemon/toml_guard.hpp"
#include "servoloop/core/error.hpp"
#include "servoloop/daemon/bus_plan.hpp"
#include "servoloop/daemon/config.hpp"
#include "servoloop/core/joint.hpp"

namespace servoloop::daemon {
namespace detail {
namespace {

constexpr std::size_t kMaxSocketPath = 107;  // sizeof(sockaddr_un::sun_path) - 1 (the NUL)
constexpr std::uint32_t kMaxMode = 0777;

// --- sections --------------------------------------------------------------------------------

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
    r.read("max_clients", c.max_clients);
    r.read("idle_timeout_ms", c.idle_timeout_ms);
    r.read("max_unread_bytes", c.max_unread_bytes);
    r.read("group", c.group);
    r.read("read_only_group", c.read_only_group);
    r.read("max_requests_per_s", c.max_requests_per_s);
    if (!c.read_only_group.empty() && (c.mode & 0002) == 0) {
      r.warn("read_only_group", "the socket's mode " + octal_mode(c.mode) +
                                    " lets no one outside its owner and socket.group connect, so members of '" +
                                    c.read_only_group + "' cannot reach it (give others write, e.g. mode = \"0666\"; "
                                    "the peer-credential check still decides who is served)");
    }
  }
  const std::string problem = socket_path_problem(c.path);
  if (path.empty() && !problem.empty()) {
    ctx.diag.error({}, "socket.path", "the default socket path is too long (" + problem +
                                          "); set socket.path or a shorter $SERVOLOOP_RUNTIME_DIR");
  }
  return c;
}

// The bit rates of CiA 301's bit timing table (and 100 kbit/s, common elsewhere), and the CAN FD
// data rates of CiA 601-1's recommendations.
constexpr std::uint32_t kBitrates[] = {10000, 20000, 50000, 100000, 125000, 250000, 500000, 800000, 1000000};
constexpr std::uint32_t kDataBitrates[] = {1000000, 2000000, 4000000, 5000000, 8000000};

template <std::size_t N>
bool one_of(std::uint32_t value, const std::uint32_t (&set)[N]) {
  return std::find(std::begin(set), std::end(set), value) != std::end(set);
}

void check_bitrates(const TableReader& r, const BusConfig& b) {
  if (const toml::node* n = r.find("bitrate", false); n != nullptr && !one_of(b.bitrate, kBitrates)) {
    r.reject("bitrate", *n, "not a standard CAN bit rate");
  }
  if (const toml::node* n = r.find("data_bitrate", false); n != nullptr && b.data_bitrate != 0) {
    if (!b.fd) r.reject("data_bitrate", *n, "a data bit rate needs fd = true");
    else if (!one_of(b.data_bitrate, kDataBitrates)) r.reject("data_bitrate", *n, "not a standard CAN FD data bit rate");
  }
}

BusConfig read_bus(std::string name, const TableReader& r) {
  BusConfig b;
  b.name = std::move(name);
  read_described(r, b);
  check_bitrates(r, b);
  if (b.max_load_percent > 100.0) {
    r.warn("max_load_percent", format_number(b.max_load_percent) +
                                   " plans more traffic than the bus can carry: replies will be late or lost on a "
                                   "real bus (for simulation only)");
  }
  if (!b.interface.empty()) {
    // Two Bus objects on one interface would each see every frame and answer twice.
    const auto [it, fresh] = r.ctx().interface_owner.emplace(b.interface, b.name);
    if (!fresh) r.reject("interface", *r.find("interface"), "already used by bus " + quote(it->second));
  }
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

// The node id range of the joint's protocol (the schema allows their union).
void check_node_range(const TableReader& r, const JointConfig& j) {
  const drivers::ProtocolInfo& p = *j.protocol;
  if (j.node_id >= p.node_id_min && j.node_id <= p.node_id_max) return;
  r.reject("node_id", *r.find("node_id"), std::string(p.name) + " node ids are " + p.node_id_range());
}

// The model names the joint's protocol knows: the caller's catalogue, else the protocol's own.
std::vector<std::string> known_models(const Context& ctx, const drivers::ProtocolInfo& p) {
  if (ctx.options.known_models) return ctx.options.known_models(p);
  const auto names = p.models != nullptr ? p.models() : std::span<const std::string_view>{};
  return {names.begin(), names.end()};
}

void read_model(const TableReader& r, JointConfig& j) {
  const drivers::ProtocolInfo* protocol = j.protocol;
  if (protocol != nullptr && protocol->needs_model && r.find("model", false) == nullptr) {
    r.ctx().diag.error(r.where(), r.key_path("model"),
                       "required for protocol " + quote(protocol->name) + "; expected " + describe(r.spec("model").rule));
  }
  if (!r.read("model", j.model) || protocol == nullptr) return;
  const std::vector<std::string> known = known_models(r.ctx(), *protocol);
  if (known.empty() || std::find(known.begin(), known.end(), j.model) != known.end()) return;
  const std::vector<std::string_view> names(known.begin(), known.end());
  r.reject("model", *r.find("model"),
           join_notes({"unknown model for protocol " + std::string(protocol->name), did_you_mean(j.model, names),
                       "known models: " + join_list(names, false)}));
}

// The drive table's keys the protocol reads; the others are legal but have no effect.
void read_drive(const TableReader& parent, const toml::table& t, JointConfig& j) {
  const TableReader r(parent.ctx(), t, parent.key_path("drive"), table_spec("joints.<name>.drive"));
  const std::vector<std::string_view> read = read_described(r, j.drive);
  j.drive_timeout_stated = std::find(read.begin(), read.end(), "timeout_ms") != read.end();
  if (j.protocol == nullptr) return;
  const std::string effect = "has no effect for protocol " + quote(j.protocol->name);
  if (j.protocol->drive_keys.empty()) {
    parent.warn("drive", effect);
    return;
  }
  for (const KeySpec& key : r.spec_keys()) {
    if (!j.protocol->reads_drive_key(key.name) && r.find(key.name, false) != nullptr) r.warn(key.name, effect);
  }
}

// A protocol that cannot set its drives' own command timeout over CAN (no set_up) needs the
// file to state it: servoloopd refuses to start without it (Runtime::enable), unless
// loop.require_drive_watchdog = false, which is warned here for each such joint.
void check_drive_timeout(const TableReader& r, const JointConfig& j) {
  if (j.protocol == nullptr || j.protocol->set_up != nullptr || j.drive_timeout_stated) return;
  if (r.ctx().require_drive_watchdog) return;
  r.warn("drive", "no drive.timeout_ms: " + std::string(j.protocol->name) +
                      " drives' own command timeout cannot be set or read over CAN, and none is stated: nothing is "
                      "known to stop this drive if servoloopd dies");
}

// The reaction must be one the protocol's drives can carry out; the checks it implies are on.
void read_fault(const TableReader& parent, const toml::table& t, JointConfig& j) {
  const TableReader r(parent.ctx(), t, parent.key_path("fault"), table_spec("joints.<name>.fault"));
  read_described(r, j.fault);
  if (r.find("following_error", false) != nullptr && j.fault.following_error_rad == 0.0) {
    r.warn("following_error", "0: a joint that does not follow its setpoint (blocked, reversed, slipping) is not noticed");
  }
  if (r.find("brake_decel", false) != nullptr && j.fault.brake_decel_rad_s2 == 0.0) {
    r.warn("brake_decel", "0: position limits are checked at the limit, so a joint at speed is braked past it");
  }
  if (j.fault.reaction == drivers::FaultReaction::kZeroTorque) {
    r.warn("reaction", "\"zero_torque\": a joint at speed coasts until its drive is disabled");
  }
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

// The controller type written in the table, if it names one (the table's keys depend on it).
std::optional<ControllerType> peek_type(const toml::table& t) {
  const auto* type = t.get_as<std::string>("type");
  if (type == nullptr) return std::nullopt;
  const auto names = controller_type_names();
  const auto it = std::find(names.begin(), names.end(), type->get());
  if (it == names.end()) return std::nullopt;
  return static_cast<ControllerType>(it - names.begin());
}

/// The controller table of a joint (one joint, pid allowed) or a group of joints. With no joints
/// (a group member did not resolve) only its type is checked: the keys depend on the members.
ControllerConfig read_controller(const TableReader& parent, const toml::table& t, std::span<JointConfig* const> joints,
                                 bool for_group) {
  const ControllerKind& kind = controller_kind(peek_type(t).value_or(ControllerType::kPid));
  const TableReader r(parent.ctx(), t, parent.key_path("controller"), table_spec(kind.table));
  ControllerConfig c;
  r.read_choice("type", c.type);
  if (for_group && !kind.group_allowed && r.find("type", false) != nullptr) {
    std::vector<std::string_view> allowed;
    for (const ControllerKind& k : controller_kinds()) {
      if (k.group_allowed) allowed.push_back(k.name);
    }
    r.reject("type", *r.find("type"), "a group's controller is " + join_words(allowed, true, "or"));
  }
  if (!joints.empty()) kind.read(r, c, joints);
  return c;
}

ObserverConfig read_observer(const TableReader& r) {
  ObserverConfig o;
  const std::vector<std::string_view> read = read_described(r, o);
  const bool has_alpha = std::find(read.begin(), read.end(), "alpha") != read.end();
  const bool has_beta = std::find(read.begin(), read.end(), "beta") != read.end();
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

control::MotionLimits read_trajectory(const TableReader& r, const JointConfig& j) {
  control::MotionLimits t;
  read_described(r, t);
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
  std::size_t protocol = 0;
  if (r.read_choice("protocol", protocol)) j.protocol = &drivers::protocols()[protocol];
  if (read_node_id(r, j) && j.protocol != nullptr) check_node_range(r, j);
  read_model(r, j);
  if (const toml::table* t = r.read_table("drive", false)) read_drive(r, *t, j);
  check_drive_timeout(r, j);
  if (const toml::table* t = r.read_table("fault", false)) read_fault(r, *t, j);
  const bool limits_ok = read_position_limits(r, j);
  r.read("velocity_limit", j.velocity_limit_rad_s);
  r.read("torque_limit", j.torque_limit_nm);
  read_initial_setpoint(r, j, limits_ok);
  // Required unless a group runs the joint: read_groups() checks that once groups are known.
  if (const toml::table* t = r.read_table("controller", false)) {
    JointConfig* const self = &j;
    j.controller = read_controller(r, *t, {&self, 1}, false);
  }
  if (const toml::table* t = r.read_table("trajectory", false)) {
    j.trajectory = read_trajectory(TableReader(r.ctx(), *t, r.key_path("trajectory"),
                                               table_spec("joints.<name>.trajectory")),
                                   j);
  }
  if (const toml::table* t = r.read_table("observer", false)) {
    j.observer = read_observer(TableReader(r.ctx(), *t, r.key_path("observer"), table_spec("joints.<name>.observer")));
  }
  // Only --simulate uses it (daemon::sim_motor_spec); it is checked either way.
  if (const toml::table* t = r.read_table("sim", false)) {
    read_described(TableReader(r.ctx(), *t, r.key_path("sim"), table_spec("joints.<name>.sim")), j.sim);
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

/// Where each joint was defined, whether it has its own controller table, and where its fault
/// reaction was chosen (the fault table's reaction key, the fault table, or the joint's table).
struct JointSite {
  Region at;
  bool has_controller = false;
  Region reaction_at;
};

Region reaction_region(const TableReader& r) {
  const toml::node* fault = r.find("fault", false);
  if (fault == nullptr || !fault->is_table()) return r.where();
  const toml::node* reaction = fault->as_table()->get("reaction");
  return reaction != nullptr ? reaction->source() : fault->source();
}

// The reaction must be one the joint's drive can carry out in the mode its controller gives it
// (known once groups are read); hold on an impedance drive needs its stiffness.
void check_reaction(Context& ctx, const JointConfig& j, const Region& at) {
  if (j.protocol == nullptr) return;
  const drivers::FaultReaction reaction = j.fault.reaction;
  const CommandMode mode = j.drive_control.mode;
  const std::string path = join_path(join_path("joints", j.name), "fault");
  const std::string name = quote(drivers::kFaultReactionNames[static_cast<std::size_t>(reaction)]);
  if (!j.protocol->can_react(reaction, mode)) {
    std::vector<std::string_view> names;
    for (std::size_t k = 0; k < drivers::kFaultReactionNames.size(); ++k) {
      if (j.protocol->can_react(static_cast<drivers::FaultReaction>(k), mode)) names.push_back(drivers::kFaultReactionNames[k]);
    }
    std::string message = "expected a reaction the joint's drive can carry out, found " + name + "; protocol " +
                          quote(j.protocol->name) + " drives in " +
                          std::string(kCommandModeNames[static_cast<std::size_t>(mode)]) + " mode can " +
                          join_words(names, true, "or");
    if (mode != CommandMode::kTorque && reaction == drivers::FaultReaction::kZeroTorque) {
      message += " (a drive following a target cannot be told zero torque; \"disable\" coasts it)";
    } else if (reaction == drivers::FaultReaction::kHold && !j.protocol->impedance) {
      message += " (\"hold\" needs a drive that follows a position: controller type \"drive_position\")";
    }
    ctx.diag.error(at, join_path(path, "reaction"), message);
    return;
  }
  if (reaction != drivers::FaultReaction::kHold) return;
  if (j.protocol->impedance && j.fault.hold_kp_nm_per_rad <= 0.0) {
    ctx.diag.error(at, join_path(path, "hold_kp"), "required > 0 with reaction = " + name);
  } else if (!j.protocol->impedance && j.fault.hold_kp_nm_per_rad > 0.0) {
    ctx.diag.warning(at, join_path(path, "hold_kp"),
                     "has no effect: a drive_position " + std::string(j.protocol->name) +
                         " drive holds with its own gains");
  }
}

void read_joints(const TableReader& root, Config& config, std::vector<JointSite>& sites) {
  Context& ctx = root.ctx();
  Region overflow_at{};
  root.for_each_named("joints", table_spec("joints.<name>"),
                      [&](std::string name, const Region& at, const TableReader& r) {
                        if (config.joints.size() == kMaxJoints) overflow_at = at;
                        config.joints.push_back(read_joint(std::move(name), r));
                        sites.push_back({r.where(), r.find("controller", false) != nullptr, reaction_region(r)});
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
    std::vector<JointConfig*> members;
    for (const std::size_t i : g.indices) members.push_back(&config.joints[i]);
    // A member listed wrongly is reported above; the controller's keys are read once all resolved.
    if (members.size() != g.joints.size()) members.clear();
    g.controller = read_controller(r, *t, members, true);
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

std::string join_joints(const std::vector<std::string>& names) {
  std::string out;
  for (const std::string& n : names) out += (out.empty() ? "" : ", ") + n;
  return out;
}

// A bus whose planned traffic exceeds its max_load_percent at the loop's rate is refused, with the
// numbers and what would fit; over 85 % it is said at every start.
void check_bus_loads(Context& ctx, const Config& config) {
  constexpr double kWarnPercent = 85.0;
  for (const BusConfig& b : config.buses) {
    BusPlan plan;
    try {
      plan = plan_bus(config, b);
    } catch (const ConfigError&) {
      continue;  // a drive that cannot be made (a model only the caller's ParseOptions knows) says so at start
    }
    const double worst = 100.0 * plan.load.load_worst;
    if (worst <= std::min(kWarnPercent, b.max_load_percent)) continue;
    const auto at = ctx.bus_at.find(b.name);
    const Region where = at != ctx.bus_at.end() ? at->second : Region{};
    const std::string numbers =
        "the traffic of joint(s) " + join_joints(plan.joints) + " takes " + format_number(std::round(10 * worst) / 10) +
        " % of the bus's time in the worst case (" + format_number(std::round(1000 * plan.load.load_nominal) / 10) +
        " % without stuff bits) at " + format_number(config.loop.rate_hz) + " Hz and " + format_number(b.bitrate) +
        " bit/s";
    if (worst <= b.max_load_percent) {
      if (b.max_load_percent <= 100.0) {  // over 85 % (a limit over 100 is warned about on its own)
        ctx.diag.warning(where, "buses." + b.name, numbers + "; little is left for error frames and retransmissions");
      }
      continue;
    }
    // The load is a * rate + s: per-cycle frames scale with the rate, per-second ones do not.
    // From the load at 1 and 2 Hz: a = L(2) - L(1), s = 2 L(1) - L(2).
    const double at_1hz = can::bus_load(plan.frames, plan.rates, 1.0).load_worst;
    const double at_2hz = can::bus_load(plan.frames, plan.rates, 2.0).load_worst;
    const double per_second_share = 2.0 * at_1hz - at_2hz;
    const double fitting_hz = (b.max_load_percent / 100.0 - per_second_share) / (at_2hz - at_1hz);
    ctx.diag.error(where, "buses." + b.name,
                   numbers + ", over max_load_percent = " + format_number(b.max_load_percent) + ". It fits at " +
                       format_number(std::floor(fitting_hz)) +
                       " Hz or less, with some joints on another bus, or at a higher bit rate (`servoloopd --check` "
                       "lists every frame; docs/can.md \"Bus load\")");
  }
}

// Settings that switch a safety check off are legal, and said so at every start.
void read_loop(const TableReader& r, LoopConfig& loop) {
  read_described(r, loop);
  if (r.find("overrun_limit", false) != nullptr && loop.overrun_limit == 0) {
    r.warn("overrun_limit", "0: missed deadlines are only counted; a loop that cannot keep its rate never faults");
  }
  if (r.find("require_drive_watchdog", false) != nullptr && !loop.require_drive_watchdog) {
    r.warn("require_drive_watchdog",
           "false: servoloopd starts even when a drive's own command timeout is not confirmed; if servoloopd dies, "
           "such a drive may keep its last command");
  }
}

Config read_document(Context& ctx, const toml::table& root_table) {
  const TableReader root(ctx, root_table, "", table_spec(""));
  Config config;
  if (const toml::table* t = root.read_table("loop")) read_loop(TableReader(ctx, *t, "loop", table_spec("loop")), config.loop);
  ctx.require_drive_watchdog = config.loop.require_drive_watchdog;
  config.socket = read_socket(ctx, root.read_table("socket"));
  if (const toml::table* t = root.read_table("telemetry")) {
    read_described(TableReader(ctx, *t, "telemetry", table_spec("telemetry")), config.telemetry);
  }
  read_buses(root, config);
  std::vector<JointSite> sites;
  read_joints(root, config, sites);
  read_groups(root, config, sites);
  for (std::size_t i = 0; i < config.joints.size() && i < sites.size(); ++i) {
    check_reaction(ctx, config.joints[i], sites[i].reaction_at);
  }
  if (!ctx.diag.has_errors()) check_bus_loads(ctx, config);
  return config;
}

}  // namespace
}  // namespace detail

Config parse_config(std::string_view toml_text, std::string_view source_name, const ParseOptions& options) {
  detail::Diagnostics diag{std::string(source_name)};
  toml::table root;
  if (const auto flaw = detail::toml_guard(toml_text)) {
    const toml::source_position at{static_cast<toml::source_index>(flaw->line),
                                   static_cast<toml::source_index>(flaw->column)};
    diag.error(toml::source_region{at, at, nullptr}, "", "TOML syntax error: " + flaw->message);
    diag.throw_if_errors();
  }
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
