#include "daemon/config_schema.hpp"

#include <algorithm>
#include <array>
#include <cctype>
#include <cmath>
#include <stdexcept>

#include "daemon/config_text.hpp"
#include "servoloop/daemon/config.hpp"

namespace servoloop::daemon::detail {
namespace {

// --- string acceptors ----------------------------------------------------------------------

bool non_empty(std::string_view text) { return !text.empty(); }

bool is_name_char(char c) {
  return std::isalnum(static_cast<unsigned char>(c)) != 0 || c == '_' || c == '-';
}

// Bus and joint names end up in CSV headers, socket commands and log lines: keep them plain.
bool plain_name(std::string_view text) {
  constexpr std::size_t kMaxName = 64;
  return !text.empty() && text.size() <= kMaxName && std::all_of(text.begin(), text.end(), is_name_char);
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

bool printable(std::string_view text) {
  return !text.empty() && std::all_of(text.begin(), text.end(), [](char c) {
    return std::isprint(static_cast<unsigned char>(c)) != 0;
  });
}

// --- rule builders: read like the reference table ---------------------------------------

constexpr Rule table() { return {.kind = Kind::kTable}; }
constexpr Rule named_tables() {
  return {.kind = Kind::kNamedTables,
          .form = "names of 1..64 characters of [A-Za-z0-9_-]",
          .accepts = plain_name};
}
constexpr Rule boolean() { return {.kind = Kind::kBool}; }
constexpr Rule integer_in(double lo, double hi, std::string_view form = {}) {
  return {.kind = Kind::kInteger, .min = lo, .max = hi, .form = form};
}
constexpr Rule number_in(double lo, double hi, std::string_view unit) {
  return {.kind = Kind::kNumber, .min = lo, .max = hi, .unit = unit};
}
constexpr Rule number_at_least(double lo, std::string_view unit) {
  return {.kind = Kind::kNumber, .min = lo, .max = kInf, .max_exclusive = true, .unit = unit};
}
constexpr Rule number_above(double lo, std::string_view unit) {
  return {.kind = Kind::kNumber, .min = lo, .max = kInf, .min_exclusive = true,
          .max_exclusive = true, .unit = unit};
}
constexpr Rule number_above_or_inf(double lo, std::string_view unit) {
  return {.kind = Kind::kNumber, .min = lo, .max = kInf, .min_exclusive = true, .unit = unit};
}
constexpr Rule finite_number() {
  return {.kind = Kind::kNumber, .min = -kInf, .max = kInf, .min_exclusive = true,
          .max_exclusive = true};
}
constexpr Rule string_of(bool (*accepts)(std::string_view), std::string_view form) {
  return {.kind = Kind::kString, .form = form, .accepts = accepts};
}
constexpr Rule choice(std::span<const std::string_view> names) {
  return {.kind = Kind::kChoice, .choices = names};
}
constexpr Rule matrix(std::string_view shape) { return {.kind = Kind::kMatrix, .form = shape}; }
constexpr Rule matrix_or_list(std::string_view shape) { return {.kind = Kind::kMatrixOrList, .form = shape}; }

// --- the schema ------------------------------------------------------------------------------

constexpr std::array kRootKeys{
    KeySpec{"loop", table(), false, "the control thread"},
    KeySpec{"socket", table(), false, "the control socket"},
    KeySpec{"telemetry", table(), false, "recording of per-cycle records"},
    KeySpec{"buses", named_tables(), false, "CAN interfaces, one table per bus; the key is its name"},
    KeySpec{"joints", named_tables(), true,
            "joints, one table per joint; the key is its name, file order is the joint index"},
    KeySpec{"groups", named_tables(), false,
            "controllers of several joints, one table per group; the key is its name"},
};

constexpr std::array kLoopKeys{
    KeySpec{"rate_hz", number_in(1, 20000, "[Hz]"), false, "control rate; the period is 1/rate_hz"},
    KeySpec{"priority", integer_in(0, 99), false,
            "SCHED_FIFO priority of the control thread; 0 = don't ask for real-time scheduling"},
    KeySpec{"cpu", integer_in(-1, 1023), false, "CPU the control thread is pinned to; -1 = no pinning"},
    KeySpec{"lock_memory", boolean(), false,
            "mlockall() before starting, so page faults cannot stall the loop"},
    KeySpec{"watchdog_cycles", integer_in(1, 100000), false,
            "a joint whose feedback is missing this many consecutive cycles faults the loop"},
    KeySpec{"overrun_limit", integer_in(0, 1000000), false,
            "0 = only count overruns; N > 0 = fault after N consecutive overruns"},
    KeySpec{"tx_blocked_cycles", integer_in(1, 1000000), false,
            "a bus that refuses frames (transmit queue full) this many consecutive cycles faults the loop"},
};

constexpr std::array kSocketKeys{
    KeySpec{"path", string_of(path_text, "a path of at most 107 bytes (sockaddr_un)"), false,
            "Unix socket clients connect to; relative to the config file's directory",
            "\"/run/servoloop/servoloopd.sock\", or \"$SERVOLOOP_RUNTIME_DIR/servoloopd.sock\" "
            "when that variable is set"},
    KeySpec{"mode", {.kind = Kind::kOctalMode}, false, "permission bits of the socket file"},
};

constexpr std::array kTelemetryKeys{
    KeySpec{"csv", string_of(path_text, "a file path"), false,
            "CSV file of telemetry records; relative to the config file's directory",
            "none (no CSV)"},
    KeySpec{"ring_capacity", integer_in(16, 1048576), false,
            "records buffered between the loop and the writer (rounded up to a power of two)"},
    KeySpec{"decimation", integer_in(1, 1000000), false, "record every Nth cycle"},
};

constexpr std::array kBusKeys{
    KeySpec{"interface",
            string_of(interface_name, "a Linux interface name of 1..15 characters of [A-Za-z0-9_.-], "
                                      "used by one bus only"),
            true, "network interface of the bus (can0, vcan0)"},
    KeySpec{"fd", boolean(), false, "CAN FD frames enabled"},
    KeySpec{"sync", boolean(), false,
            "send a CANopen SYNC (id 0x080) after the cycle's command frames (CiA 402 drives latch RPDOs on it)"},
};

constexpr std::array kJointKeys{
    KeySpec{"bus", string_of(non_empty, "the name of a [buses.<name>] table"), true,
            "bus the joint's drive is on"},
    KeySpec{"protocol", choice(kProtocolNames), true, "drive protocol"},
    KeySpec{"node_id", integer_in(0, 127, "unique per bus; mit and cia402: 1..127, odrive: 0..62"), true,
            "node id of the drive"},
    KeySpec{"model", string_of(printable, "a drive model name such as \"AK80-6\""), false,
            "drive model; the protocol's codec knows the valid names", "required for mit; unused otherwise"},
    KeySpec{"drive", table(), false, "unit mapping of odrive and cia402 drives", "gear 1, no scaling table"},
    KeySpec{"position_limits", {.kind = Kind::kNumberPair, .unit = "[rad]"}, false,
            "allowed joint positions [min, max]"},
    KeySpec{"velocity_limit", number_above(0, "[rad/s]"), false, "bound on |velocity|"},
    KeySpec{"torque_limit", number_above(0, "[N m]"), true, "bound on |torque| commanded"},
    KeySpec{"initial_setpoint", {.kind = Kind::kHoldOrNumber, .unit = "[rad]", .form = "within position_limits"},
            false, "setpoint at enable: \"hold\" = the position measured at enable"},
    KeySpec{"controller", table(), false, "the joint's controller; not allowed when a group runs the joint",
            "required unless the joint is in a group"},
    KeySpec{"trajectory", table(), false,
            "setpoint shaping: the client's position is a target reached within these limits",
            "none (setpoints used as sent)"},
    KeySpec{"observer", table(), false,
            "estimator of position and velocity in front of the controller",
            "none (the controller sees the drive's values)"},
};

constexpr std::array kDriveKeys{
    KeySpec{"gear_ratio", number_above(0, ""), false, "motor turns per joint turn (odrive, cia402)"},
    KeySpec{"increments_per_rev", number_above(0, ""), false, "cia402: position increments per motor turn (608Fh)"},
    KeySpec{"rated_torque", number_above(0, "[N m]"), false,
            "cia402: motor rated torque (6076h); target and actual torque are per mille of it"},
    KeySpec{"heartbeat_ms", integer_in(0, 65535), false,
            "cia402: heartbeat period the node is told to produce (1017h); 0 = none"},
};

constexpr std::array kControllerKeys{
    KeySpec{"type", choice(kControllerTypeNames), true, "controller kind"},
    KeySpec{"kp", number_at_least(0, "[N m/rad]"), true, "proportional gain"},
    KeySpec{"ki", number_at_least(0, "[N m/(rad s)]"), false, "integral gain"},
    KeySpec{"kd", number_at_least(0, "[N m s/rad]"), false, "derivative gain"},
    KeySpec{"tf", number_at_least(0, "[s]"), false, "derivative filter time constant; 0 = unfiltered"},
    KeySpec{"derivative", choice(kDerivativeModeNames), false,
            "\"measured\" = the drive's velocity (no differentiation); "
            "\"filtered\" = position differentiated through tf; "
            "\"moving_average\" = mean of the last derivative_window differences"},
    KeySpec{"derivative_window", integer_in(1, 1000), false,
            "backward differences averaged by derivative = \"moving_average\""},
    KeySpec{"anti_windup", choice(kAntiWindupNames), false, "integrator protection while saturated"},
    KeySpec{"tt", number_at_least(0, "[s]"), false,
            "tracking time of back_calculation; 0 = automatic"},
    KeySpec{"integral_limit", number_above_or_inf(0, "[N m]"), false, "bound on |I|"},
    KeySpec{"b", finite_number(), false, "setpoint weight of the P term"},
    KeySpec{"c", finite_number(), false, "setpoint weight of the D term"},
    KeySpec{"torque_rate_limit", number_above_or_inf(0, "[N m/s]"), false,
            "bound on how fast the torque command may change"},
    KeySpec{"deadband", number_at_least(0, "[rad]"), false,
            "position errors smaller than this count as zero"},
    KeySpec{"continuous", boolean(), false,
            "continuous joint: position errors wrapped to [-pi, pi] (angle wrap)"},
};

constexpr std::array kStateFeedbackKeys{
    KeySpec{"type", choice(kControllerTypeNames), true,
            "\"state_feedback\" = the given gain; \"lqr\" = gain of lqr(a, b, q, r); "
            "\"place\" = gain placing the closed-loop poles of (a, b)"},
    KeySpec{"gain", matrix("N rows of 2N, N = number of joints; x = [positions, velocities]"), false,
            "K of tau = tau_ff + K (x_ref - x) (state_feedback: required)"},
    KeySpec{"a", matrix("2N rows of 2N"), false, "continuous model x' = A x + B tau (lqr, place: required)"},
    KeySpec{"b", matrix("2N rows of N"), false, "input matrix of the model (lqr, place: required)"},
    KeySpec{"q", matrix_or_list("2N x 2N, or its diagonal of 2N entries, symmetric >= 0"), false,
            "state weight (lqr: required)"},
    KeySpec{"r", matrix_or_list("N x N, or its diagonal of N entries, symmetric > 0"), false,
            "input weight (lqr: required)"},
    KeySpec{"poles", {.kind = Kind::kPoles, .unit = "[1/s]", .form = "2N poles, complex ones in conjugate pairs"},
            false, "closed-loop poles (place: required)"},
};

constexpr std::array kDynamicsControllerKeys{
    KeySpec{"type", choice(kControllerTypeNames), true,
            "\"computed_torque\" = tau = M(q) (qdd_d + kd e' + kp e) + C(q, qd) qd + g(q); "
            "\"gravity_pd\" = tau = kp e + kd e' + g(q)"},
    KeySpec{"urdf", string_of(path_text, "a file path"), true,
            "URDF of the robot; relative to the config file's directory"},
    KeySpec{"kp", {.kind = Kind::kNumberList, .min = 0, .form = "N numbers >= 0, one per joint"}, true,
            "stiffness per joint (computed_torque: [1/s^2], the error's s^0 coefficient; gravity_pd: [N m/rad])"},
    KeySpec{"kd", {.kind = Kind::kNumberList, .min = 0, .form = "N numbers >= 0, one per joint"}, true,
            "damping per joint (computed_torque: [1/s]; gravity_pd: [N m s/rad])"},
    KeySpec{"urdf_joints",
            {.kind = Kind::kNameList, .form = "N URDF joint names, in the URDF's coordinate order"}, false,
            "the URDF joint each joint is; the URDF's moving joints must be exactly these, in this order",
            "the joints' own names"},
    KeySpec{"gravity",
            {.kind = Kind::kNumberList, .min = -kInf, .min_exclusive = true, .max_exclusive = true, .unit = "[m/s^2]",
             .form = "3 finite numbers, the URDF base frame's x, y, z"},
            false, "gravity acceleration in the URDF's base frame", "[0.0, 0.0, -9.81]"},
};

constexpr std::array kObserverKeys{
    KeySpec{"type", choice(kObserverTypeNames), true,
            "\"alpha_beta\" = steady-state alpha-beta tracker; \"kalman\" = Kalman filter on the "
            "constant-velocity model (its gain converges from the prior)"},
    KeySpec{"alpha", number_in(0, 2, ""), false,
            "alpha_beta: position gain; with beta, replaces the gains from accel_std and resolution", "0 (derived)"},
    KeySpec{"beta", number_in(0, 2, ""), false, "alpha_beta: velocity gain (beta/dt per sample)", "0 (derived)"},
    KeySpec{"accel_std", number_above(0, "[rad/s^2]"), false,
            "standard deviation of the white acceleration the model allows (process noise)"},
    KeySpec{"resolution", number_at_least(0, "[rad]"), false,
            "encoder resolution: measurement noise q^2/12; 0 = the drive protocol's position step"},
};

constexpr std::array kGroupKeys{
    KeySpec{"joints",
            {.kind = Kind::kNameList, .form = "names of joints defined in [joints], each in one group at most",
             .accepts = plain_name},
            true, "the joints the group's controller runs, in its order"},
    KeySpec{"controller", table(), true, "the group's controller (type state_feedback, lqr, place, computed_torque or gravity_pd)"},
};

constexpr std::array kTrajectoryKeys{
    KeySpec{"max_velocity", number_above(0, "[rad/s]"), true, "bound on the setpoint's |velocity|"},
    KeySpec{"max_acceleration", number_above(0, "[rad/s^2]"), true,
            "bound on the setpoint's |acceleration|"},
    KeySpec{"max_jerk", number_above(0, "[rad/s^3]"), true, "bound on the setpoint's |jerk|"},
};

constexpr std::array kTables{
    TableSpec{"", "The top level holds only these tables.", kRootKeys},
    TableSpec{"loop", "The control thread. Every key is optional.", kLoopKeys},
    TableSpec{"socket", "The control socket of servoloopd. Every key is optional.", kSocketKeys},
    TableSpec{"telemetry", "Per-cycle records. Every key is optional.", kTelemetryKeys},
    TableSpec{"buses.<name>", "One table per CAN bus; joints refer to it by <name>.", kBusKeys},
    TableSpec{"joints.<name>", "One table per joint, in joint-index order.", kJointKeys},
    TableSpec{"joints.<name>.drive",
              "Optional. How an odrive or cia402 drive's units map to the joint. The daemon's "
              "controllers command torque: ODrive torque control (Set_Input_Torque), CiA 402 cyclic "
              "synchronous torque (mode 10, RPDO then SYNC).",
              kDriveKeys},
    TableSpec{"joints.<name>.controller", "The joint's controller; with type = \"pid\" a 2-DOF PID.",
              kControllerKeys},
    TableSpec{"joints.<name>.observer",
              "Optional. Each cycle the estimator takes the joint's newly measured position; the "
              "controller then sees its position and velocity instead of the drive's.",
              kObserverKeys},
    TableSpec{"groups.<name>", "One table per group of joints run by one controller.", kGroupKeys},
    TableSpec{"<controller>",
              "`[joints.<name>.controller]` or `[groups.<name>.controller]` with type = "
              "\"state_feedback\", \"lqr\" or \"place\": tau = tau_ff + K (x_ref - x) on "
              "x = [q_1..q_N, qd_1..qd_N] of the N joints (N = 1 for a joint), clamped to each "
              "joint's torque_limit. lqr and place compute K when the file is loaded, so an "
              "unstabilizable model is reported with the offending eigenvalue.",
              kStateFeedbackKeys},
    TableSpec{"<dynamics controller>",
              "`[joints.<name>.controller]` or `[groups.<name>.controller]` with type = "
              "\"computed_torque\" or \"gravity_pd\": a rigid-body model from a URDF (RNEA, CRBA; "
              "docs/dynamics.md) cancels the arm's dynamics (computed_torque: the error obeys "
              "e'' + kd e' + kp e = 0) or its gravity (gravity_pd). The URDF is loaded when the "
              "file is, and its moving joints must be the group's joints in order. Torques are "
              "clamped to each joint's torque_limit; the setpoints' acceleration is the "
              "feedforward qdd_d.",
              kDynamicsControllerKeys},
    TableSpec{"joints.<name>.trajectory",
              "Optional. When present, each cycle a jerk-limited filter moves the joint's setpoint "
              "(position, velocity, acceleration) towards the client's position, which becomes a "
              "target; the sent velocity is then ignored. Every key is required.",
              kTrajectoryKeys},
};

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

std::span<const TableSpec> schema_tables() { return kTables; }

const TableSpec& table_spec(std::string_view path) {
  for (const TableSpec& t : kTables) {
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
