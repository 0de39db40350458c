#include "daemon/config_schema.hpp"

#include <algorithm>
#include <array>
#include <cctype>
#include <cmath>
#include <stdexcept>
#include <utility>
#include <vector>

#include "daemon/config_text.hpp"
#include "daemon/controllers.hpp"
#include "servoloop/daemon/config.hpp"

namespace servoloop::daemon::detail {

bool is_name_char(char c) {
  return std::isalnum(static_cast<unsigned char>(c)) != 0 || c == '_' || c == '-';
}

// What Linux dev_valid_name() accepts, restricted to characters that need no quoting anywhere.
bool interface_name(std::string_view text) {
  constexpr std::size_t kMaxInterface = 15;  // IFNAMSIZ - 1
  if (text.empty() || text.size() > kMaxInterface || text == "." || text == "..") return false;
  return std::all_of(text.begin(), text.end(), [](char c) { return is_name_char(c) || c == '.'; });
}

bool path_text(std::string_view text) {
  return !text.empty() && text.find('\0') == std::string_view::npos;
}

namespace {

// --- string acceptors ----------------------------------------------------------------------

bool non_empty(std::string_view text) { return !text.empty(); }

// Bus and joint names end up in CSV headers, socket commands and log lines: keep them plain.
bool plain_name(std::string_view text) {
  constexpr std::size_t kMaxName = 64;
  return !text.empty() && text.size() <= kMaxName && std::all_of(text.begin(), text.end(), is_name_char);
}

// A group name as useradd/groupadd accept it portably.
bool group_name(std::string_view text) {
  constexpr std::size_t kMaxGroup = 32;
  return !text.empty() && text.size() <= kMaxGroup && text.front() != '-' &&
         std::all_of(text.begin(), text.end(), [](char c) { return is_name_char(c) || c == '.'; });
}

bool printable(std::string_view text) {
  return !text.empty() && std::all_of(text.begin(), text.end(), [](char c) {
    return std::isprint(static_cast<unsigned char>(c)) != 0;
  });
}

// --- rule builders of the tables listed here (core/describe.hpp has the scalar ones) --------

constexpr Rule table() { return {.kind = Kind::kTable}; }
constexpr Rule named_tables() {
  return {.kind = Kind::kNamedTables,
          .form = "names of 1..64 characters of [A-Za-z0-9_-]",
          .accepts = plain_name};
}
constexpr Rule matrix(std::string_view shape) { return {.kind = Kind::kMatrix, .form = shape}; }
constexpr Rule matrix_or_list(std::string_view shape) { return {.kind = Kind::kMatrixOrList, .form = shape}; }

// --- the schema ------------------------------------------------------------------------------

constexpr std::array kRootKeys{
    KeySpec{"loop", table(), "the control thread"},
    KeySpec{"socket", table(), "the control socket"},
    KeySpec{"telemetry", table(), "recording of per-cycle records"},
    KeySpec{"buses", named_tables(), "CAN interfaces, one table per bus; the key is its name"},
    KeySpec{"joints", named_tables(), "joints, one table per joint; the key is its name, file order is the joint index",
            kRequired},
    KeySpec{"groups", named_tables(), "controllers of several joints, one table per group; the key is its name"},
};

constexpr std::array kSocketKeys{
    KeySpec{"path", string_of(path_text, "a path of at most 107 bytes (sockaddr_un)"),
            "Unix socket clients connect to; relative to the config file's directory", false,
            "\"/run/servoloop/servoloopd.sock\", or \"$SERVOLOOP_RUNTIME_DIR/servoloopd.sock\" "
            "when that variable is set"},
    KeySpec{"mode", {.kind = Kind::kOctalMode}, "permission bits of the socket file"},
    KeySpec{"max_clients", integer_in(1, 1024),
            "clients connected at once; when the table is full, a new client replaces the one that has been "
            "quiet for longest (that one is told why), so an operator can always reach status and stop"},
    KeySpec{"idle_timeout_ms", {.kind = Kind::kInteger, .min = 100, .max = 86400000, .unit = "[ms]"},
            "a client that sends no request this long is closed"},
    KeySpec{"max_unread_bytes", integer_in(4096, 1073741824),
            "replies a client may leave unread; a client over it is closed (and counted), so one that never "
            "reads cannot grow the daemon's memory"},
    KeySpec{"group", string_of(group_name, "a group name of this system"),
            "members may send every request (root and the daemon's own user always may); the socket file is "
            "given to this group. Checked on each connection from the peer's credentials, whatever the file's mode",
            false, "none"},
    KeySpec{"read_only_group", string_of(group_name, "a group name of this system"),
            "members may only send status; they connect through the file's mode for others (e.g. mode \"0666\")",
            false, "none"},
    KeySpec{"max_requests_per_s", integer_in(1, 1000000),
            "requests one client may send per second (bursts of a tenth of it); more wait, unread, so that "
            "client's writes block and no other client nor the loop is slowed"},
};

constexpr std::array kStateFeedbackTail{
    KeySpec{"gain", matrix("N rows of 2N, N = number of joints; x = [positions, velocities]"),
            "K of tau = tau_ff + K (x_ref - x) (state_feedback: required)"},
    KeySpec{"a", matrix("2N rows of 2N"), "continuous model x' = A x + B tau (lqr, place: required)"},
    KeySpec{"b", matrix("2N rows of N"), "input matrix of the model (lqr, place: required)"},
    KeySpec{"q", matrix_or_list("2N x 2N, or its diagonal of 2N entries, symmetric >= 0"), "state weight (lqr: required)"},
    KeySpec{"r", matrix_or_list("N x N, or its diagonal of N entries, symmetric > 0"), "input weight (lqr: required)"},
    KeySpec{"poles", {.kind = Kind::kPoles, .unit = "[1/s]", .form = "2N poles, complex ones in conjugate pairs"},
            "closed-loop poles (place: required)"},
};

constexpr std::array kDynamicsControllerTail{
    KeySpec{"urdf", string_of(path_text, "a file path"), "URDF of the robot; relative to the config file's directory",
            kRequired},
    KeySpec{"kp", {.kind = Kind::kNumberList, .min = 0, .form = "N numbers >= 0, one per joint"},
            "stiffness per joint (computed_torque: [1/s^2], the error's s^0 coefficient; gravity_pd: [N m/rad])",
            kRequired},
    KeySpec{"kd", {.kind = Kind::kNumberList, .min = 0, .form = "N numbers >= 0, one per joint"},
            "damping per joint (computed_torque: [1/s]; gravity_pd: [N m s/rad])", kRequired},
    KeySpec{"urdf_joints", {.kind = Kind::kNameList, .form = "N URDF joint names, in the URDF's coordinate order"},
            "the URDF joint each joint is; the URDF's moving joints must be exactly these, in this order", false,
            "the joints' own names"},
    KeySpec{"gravity",
            {.kind = Kind::kNumberList, .min = -kInf, .min_exclusive = true, .max_exclusive = true, .unit = "[m/s^2]",
             .form = "3 finite numbers, the URDF base frame's x, y, z"},
            "gravity acceleration in the URDF's base frame", false, "[0.0, 0.0, -9.81]"},
};

constexpr std::array kDriveControllerTail{
    KeySpec{"feedforward", choice(control::kFeedforwardNames),
            "torque feedforward sent with each target: \"none\"; \"gravity\" = g(q_d); \"inverse_dynamics\" = "
            "M(q_d) qdd_d + C(q_d, qd_d) qd_d + g(q_d), from the URDF (plus the setpoint's torque_ff, within "
            "torque_limit)",
            false, "\"none\""},
    KeySpec{"kp", {.kind = Kind::kNumberList, .min = 0, .unit = "[N m/rad]", .form = "N numbers >= 0, one per joint"},
            "drive-side stiffness per joint: mit: in every frame (drive_position: required > 0; drive_velocity: 0); "
            "odrive: pos_gain = kp / kd at enable; cia402: 0 (the drive keeps its own tuning)",
            false, "0 each (odrive: the axis's own gains)"},
    KeySpec{"kd", {.kind = Kind::kNumberList, .min = 0, .unit = "[N m s/rad]", .form = "N numbers >= 0, one per joint"},
            "drive-side damping per joint: mit: in every frame (drive_velocity: required > 0); odrive: vel_gain at "
            "enable; cia402: 0",
            false, "0 each"},
    KeySpec{"ki", {.kind = Kind::kNumberList, .min = 0, .unit = "[N m/rad]", .form = "N numbers >= 0, one per joint"},
            "odrive: the velocity loop's vel_integrator_gain at enable (joint side); mit, cia402: 0", false, "0 each"},
    KeySpec{"urdf", string_of(path_text, "a file path"),
            "URDF of the robot (feedforward gravity or inverse_dynamics: required); relative to the config file"},
    KeySpec{"urdf_joints", {.kind = Kind::kNameList, .form = "N URDF joint names, in the URDF's coordinate order"},
            "the URDF joint each joint is", false, "the joints' own names"},
    KeySpec{"gravity",
            {.kind = Kind::kNumberList, .min = -kInf, .min_exclusive = true, .max_exclusive = true, .unit = "[m/s^2]",
             .form = "3 finite numbers, the URDF base frame's x, y, z"},
            "gravity acceleration in the URDF's base frame", false, "[0.0, 0.0, -9.81]"},
};

constexpr std::array kGroupKeys{
    KeySpec{"joints",
            {.kind = Kind::kNameList, .form = "names of joints defined in [joints], each in one group at most",
             .accepts = plain_name},
            "the joints the group's controller runs, in its order", kRequired},
    KeySpec{"controller", table(),
            "the group's controller (type state_feedback, lqr, place, computed_torque, gravity_pd, drive_position or "
            "drive_velocity)", kRequired},
};

// "a and b: 1..127, c: 0..62": the protocols grouped by node id range, in table order.
std::string node_id_ranges() {
  std::vector<std::pair<std::string, std::vector<std::string_view>>> groups;
  for (const drivers::ProtocolInfo& p : drivers::protocols()) {
    const std::string range = p.node_id_range();
    auto it = std::find_if(groups.begin(), groups.end(), [&](const auto& g) { return g.first == range; });
    if (it == groups.end()) it = groups.insert(groups.end(), {range, {}});
    it->second.push_back(p.name);
  }
  std::string out;
  for (const auto& [range, names] : groups) {
    if (!out.empty()) out += ", ";
    out += join_words(names, false, "and") + ": " + range;
  }
  return out;
}

// The protocols a predicate selects, "a and b" / "a, b and c".
template <typename Pred>
std::string protocols_where(Pred pred) {
  std::vector<std::string_view> names;
  for (const drivers::ProtocolInfo& p : drivers::protocols()) {
    if (pred(p)) names.push_back(p.name);
  }
  return join_words(names, false, "and");
}

// Generated wording lives as long as the schema (the tables hold string_views into it).
struct Wording {
  std::string node_id_form, model_default, drive_doc, drive_table_doc;
  double node_id_min = 0, node_id_max = 0;  // the union of the protocols' ranges
};

const Wording& wording() {
  static const Wording w = [] {
    Wording out;
    out.node_id_form = "unique per bus; " + node_id_ranges();
    out.node_id_min = drivers::protocols().front().node_id_min;
    for (const drivers::ProtocolInfo& p : drivers::protocols()) {
      out.node_id_min = std::min(out.node_id_min, static_cast<double>(p.node_id_min));
      out.node_id_max = std::max(out.node_id_max, static_cast<double>(p.node_id_max));
    }
    out.model_default =
        "required for " + protocols_where([](const drivers::ProtocolInfo& p) { return p.needs_model; }) +
        "; unused otherwise";
    const std::string with_keys =
        protocols_where([](const drivers::ProtocolInfo& p) { return !p.drive_keys.empty(); });
    out.drive_doc = "unit mapping and own command timeout of " + with_keys + " drives";
    out.drive_table_doc = "Optional. How a drive's units map to the joint; a protocol reads only its own keys ";
    std::string lists;
    for (const drivers::ProtocolInfo& p : drivers::protocols()) {
      if (p.drive_keys.empty()) continue;
      lists += (lists.empty() ? "(" : "; ") + std::string(p.name) + ": " + join_list(p.drive_keys, false);
    }
    out.drive_table_doc += lists + ") and warns about the others. Drives: ";
    for (const drivers::ProtocolInfo& p : drivers::protocols()) {
      out.drive_table_doc += std::string(p.name) + " = " + std::string(p.doc) + "; ";
    }
    out.drive_table_doc.resize(out.drive_table_doc.size() - 2);
    out.drive_table_doc += ".";
    return out;
  }();
  return w;
}

// "mit: damp, hold, zero_torque, disable; ..." from the protocol table.
std::string reactions_by_protocol() {
  std::string out;
  for (const drivers::ProtocolInfo& p : drivers::protocols()) {
    std::vector<std::string_view> names;
    for (const drivers::FaultReaction r : p.reactions) names.push_back(drivers::kFaultReactionNames[static_cast<std::size_t>(r)]);
    if (!out.empty()) out += "; ";
    out.append(p.name).append(": ").append(join_list(names, false));
  }
  return out;
}

std::vector<KeySpec> joint_keys() {
  const Wording& w = wording();
  return {
      KeySpec{"bus", string_of(non_empty, "the name of a [buses.<name>] table"), "bus the joint's drive is on", kRequired},
      KeySpec{"protocol", choice(drivers::protocol_names()), "drive protocol", kRequired},
      KeySpec{"node_id", integer_in(w.node_id_min, w.node_id_max, w.node_id_form), "node id of the drive", kRequired},
      KeySpec{"model", string_of(printable, "a drive model name such as \"AK80-6\""),
              "drive model; the protocol's codec knows the valid names", false, w.model_default},
      KeySpec{"drive", table(), w.drive_doc, false, "gear 1, no scaling table"},
      KeySpec{"position_limits", {.kind = Kind::kNumberPair, .unit = "[rad]"}, "allowed joint positions [min, max]"},
      KeySpec{"velocity_limit", number_above(0, "[rad/s]"), "bound on |velocity|"},
      KeySpec{"torque_limit", number_above(0, "[N m]"), "bound on |torque| commanded", kRequired},
      KeySpec{"initial_setpoint", {.kind = Kind::kHoldOrNumber, .unit = "[rad]", .form = "within position_limits"},
              "setpoint at enable: \"hold\" = the position measured at enable"},
      KeySpec{"controller", table(), "the joint's controller; not allowed when a group runs the joint", false,
              "required unless the joint is in a group"},
      KeySpec{"trajectory", table(), "setpoint shaping: the client's position is a target reached within these limits",
              false, "none (setpoints used as sent)"},
      KeySpec{"observer", table(), "estimator of position and velocity in front of the controller", false,
              "none (the controller sees the drive's values)"},
      KeySpec{"fault", table(), "fault reaction, following error, braking before limits, temperature", false,
              "damp; defaults of [joints.<name>.fault]"},
      KeySpec{"sim", table(), "plant of the joint's simulated drive under servoloopd --simulate; ignored otherwise",
              false, "the protocol's default plant"},
  };
}

// The "type" key of a controller table, then the keys of its kind.
std::vector<KeySpec> controller_keys(std::string_view type_doc, std::span<const KeySpec> rest) {
  std::vector<KeySpec> out{KeySpec{"type", choice(controller_type_names()), type_doc, kRequired}};
  out.insert(out.end(), rest.begin(), rest.end());
  return out;
}

template <Described T>
std::span<const KeySpec> keys_of() {
  static const std::vector<KeySpec> keys = params_of<T>();
  return keys;
}

std::vector<TableSpec> build_tables() {
  static const std::vector<KeySpec> joints = joint_keys();
  static const std::vector<KeySpec> pid = controller_keys("controller kind", keys_of<control::PidJointOptions>());
  static const std::vector<KeySpec> feedback = controller_keys(
      "\"state_feedback\" = the given gain; \"lqr\" = gain of lqr(a, b, q, r); "
      "\"place\" = gain placing the closed-loop poles of (a, b)",
      kStateFeedbackTail);
  static const std::vector<KeySpec> model_based = controller_keys(
      "\"computed_torque\" = tau = M(q) (qdd_d + kd e' + kp e) + C(q, qd) qd + g(q); "
      "\"gravity_pd\" = tau = kp e + kd e' + g(q)",
      kDynamicsControllerTail);
  static const std::vector<KeySpec> drive_side = controller_keys(
      "\"drive_position\" = the drive follows the setpoint's position with its own loop (CiA 402 CSP, ODrive "
      "POSITION_CONTROL, MIT p_des with kp, kd), the setpoint's velocity and the feedforward going along; "
      "\"drive_velocity\" = it follows the setpoint's velocity (CSV, VELOCITY_CONTROL, MIT v_des with kd)",
      kDriveControllerTail);
  static const std::string fault_doc =
      "Optional. From the cycle a fault latches (any joint's, any bus's), every joint runs its reaction; its "
      "drive is disabled once the joint is at rest or after disable_ms, and stays disabled until a reset "
      "re-enables it (docs/safety.md). The reactions a protocol can carry out: " + reactions_by_protocol() + ".";
  return {
      TableSpec{"", "The top level holds only these tables.", kRootKeys},
      TableSpec{"loop", "The control thread. Every key is optional.", keys_of<LoopConfig>()},
      TableSpec{"socket", "The control socket of servoloopd. Every key is optional.", kSocketKeys},
      TableSpec{"telemetry", "Per-cycle records. Every key is optional.", keys_of<TelemetryConfig>()},
      TableSpec{"buses.<name>", "One table per CAN bus; joints refer to it by <name>.", keys_of<BusConfig>()},
      TableSpec{"joints.<name>", "One table per joint, in joint-index order.", joints},
      TableSpec{"joints.<name>.drive", wording().drive_table_doc, keys_of<drivers::DriveSettings>()},
      TableSpec{"joints.<name>.controller", "The joint's controller; with type = \"pid\" a 2-DOF PID.", pid},
      TableSpec{"joints.<name>.observer",
                "Optional. Each cycle the estimator takes the joint's newly measured position; the "
                "controller then sees its position and velocity instead of the drive's.",
                keys_of<ObserverConfig>()},
      TableSpec{"groups.<name>", "One table per group of joints run by one controller.", kGroupKeys},
      TableSpec{"<controller>",
                "`[joints.<name>.controller]` or `[groups.<name>.controller]` with type = "
                "\"state_feedback\", \"lqr\" or \"place\": tau = tau_ff + K (x_ref - x) on "
                "x = [q_1..q_N, qd_1..qd_N] of the N joints (N = 1 for a joint), clamped to each "
                "joint's torque_limit. lqr and place compute K when the file is loaded, so an "
                "unstabilizable model is reported with the offending eigenvalue.",
                feedback},
      TableSpec{"<dynamics controller>",
                "`[joints.<name>.controller]` or `[groups.<name>.controller]` with type = "
                "\"computed_torque\" or \"gravity_pd\": a rigid-body model from a URDF (RNEA, CRBA; "
                "docs/dynamics.md) cancels the arm's dynamics (computed_torque: the error obeys "
                "e'' + kd e' + kp e = 0) or its gravity (gravity_pd). The URDF is loaded when the "
                "file is, and its moving joints must be the group's joints in order. Torques are "
                "clamped to each joint's torque_limit; the setpoints' acceleration is the "
                "feedforward qdd_d.",
                model_based},
      TableSpec{"<drive controller>",
                "`[joints.<name>.controller]` or `[groups.<name>.controller]` with type = \"drive_position\" or "
                "\"drive_velocity\": each drive closes the loop itself, at its own rate, on its own encoder; every "
                "cycle the host sends the setpoint (shaped by [joints.<name>.trajectory] when there is one) as the "
                "drive's target, with the setpoint's velocity as velocity feedforward and a torque feedforward "
                "(docs/control-modes.md). drive_velocity joints without a trajectory table integrate the setpoint's "
                "velocity into the position the supervisor's following error is measured against.",
                drive_side},
      TableSpec{"joints.<name>.fault", fault_doc, keys_of<FaultConfig>()},
      TableSpec{"joints.<name>.trajectory",
                "Optional. When present, each cycle a jerk-limited filter moves the joint's setpoint "
                "(position, velocity, acceleration) towards the client's position, which becomes a "
                "target; the sent velocity is then ignored. Every key is required.",
                keys_of<control::MotionLimits>()},
      TableSpec{"joints.<name>.sim",
                "Optional. Used only by `servoloopd --simulate` (docs/daemon.md), ignored otherwise: the plant "
                "of the joint's simulated drive, with servoloop-sim's --motor keys of the same names and units "
                "(docs/simulator.md). A key left out is the simulator's default for the protocol. There is no "
                "gear key: the simulated drive's gear is the joint's drive.gear_ratio, so daemon and simulator "
                "agree on it.",
                keys_of<SimConfig>()},
  };
}

const std::vector<TableSpec>& tables() {
  static const std::vector<TableSpec> all = build_tables();
  return all;
}

std::string bound_text(std::string_view op, double value) {
  return std::string(op) + " " + format_number(value);
}

std::string describe_number(const Rule& rule, std::string_view noun) {
  const bool has_min = std::isfinite(rule.min);
  const bool has_max = std::isfinite(rule.max);
  const std::string article = noun.front() == 'i' ? "an " : "a ";
  if (!has_min && !has_max) return "a finite " + std::string(noun);
  std::string out = article + std::string(noun);
  if (has_min && has_max && !rule.min_exclusive && !rule.max_exclusive) {
    return out + " in " + format_number(rule.min) + " .. " + format_number(rule.max);
  }
  if (has_min) out.append(" ").append(bound_text(rule.min_exclusive ? ">" : ">=", rule.min));
  if (has_max) {
    out.append(has_min ? " and " : " ").append(bound_text(rule.max_exclusive ? "<" : "<=", rule.max));
  }
  if (rule.max == kInf && !rule.max_exclusive) out += " (inf = unbounded)";
  return out;
}

std::string describe_kind(const Rule& rule) {
  switch (rule.kind) {
    case Kind::kTable: return "a table";
    case Kind::kNamedTables: return "a table of tables";
    case Kind::kBool: return "true or false";
    case Kind::kInteger: return describe_number(rule, "integer");
    case Kind::kNumber: return describe_number(rule, "number");
    case Kind::kString: return "a string";
    case Kind::kChoice: return "one of " + join_list(rule.choices, true);
    case Kind::kOctalMode: return "an octal string of 3 or 4 digits such as \"0660\", at most \"0777\"";
    case Kind::kNumberPair: return "[min, max]: two finite numbers with min < max";
    case Kind::kHoldOrNumber: return "\"hold\" or a number";
    case Kind::kMatrix: return "an array of rows of finite numbers";
    case Kind::kMatrixOrList: return "an array of rows of finite numbers, or one array of finite numbers";
    case Kind::kPoles: return "an array of numbers or [re, im] pairs";
    case Kind::kNameList: return "an array of strings";
    case Kind::kNumberList: return "an array of numbers";
  }
  return "?";
}

}  // namespace

std::span<const TableSpec> schema_tables() { return tables(); }

const TableSpec& table_spec(std::string_view path) {
  for (const TableSpec& t : tables()) {
    if (t.path == path) return t;
  }
  throw std::logic_error("config schema has no table " + std::string(path));
}

const KeySpec& key_spec(const TableSpec& table, std::string_view name) {
  for (const KeySpec& k : table.keys) {
    if (k.name == name) return k;
  }
  throw std::logic_error("config schema has no key " + join_path(table.path, name));
}

std::string describe(const Rule& rule) {
  std::string out = describe_kind(rule);
  if (!rule.form.empty()) {
    const bool is_text = rule.kind == Kind::kString || rule.kind == Kind::kNamedTables ||
                         rule.kind == Kind::kMatrix || rule.kind == Kind::kMatrixOrList || rule.kind == Kind::kPoles ||
                         rule.kind == Kind::kNameList || rule.kind == Kind::kNumberList;
    out.append(is_text ? ": " : ", ").append(rule.form);
  }
  if (!rule.unit.empty()) out.append(" ").append(rule.unit);
  return out;
}

bool in_bounds(const Rule& rule, double value) {
  if (std::isnan(value)) return false;
  const bool above = rule.min_exclusive ? value > rule.min : value >= rule.min;
  const bool below = rule.max_exclusive ? value < rule.max : value <= rule.max;
  return above && below;
}

}  // namespace servoloop::daemon::detail
