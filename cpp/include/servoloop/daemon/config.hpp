#pragma once
// Daemon configuration: the TOML file servoloopd reads at start-up, parsed and validated in one
// pass that reports every problem at once, so a user fixes a file in one round trip instead of
// one error per restart. docs/config.md is the reference; its key table is generated from the
// same schema the validator uses (config_reference_markdown()).
#include <Eigen/Core>
#include <array>
#include <complex>
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <limits>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "servoloop/control/drive_side_controller.hpp"
#include "servoloop/control/pid_controller.hpp"
#include "servoloop/control/trajectory.hpp"
#include "servoloop/core/describe.hpp"
#include "servoloop/drivers/protocols.hpp"

namespace servoloop::daemon {

/// Controller kind of a joint or group (value of `controller.type`); the index of its row in
/// the controller table (controller_types()).
enum class ControllerType : std::uint8_t {
  kPid,
  kStateFeedback,
  kLqr,
  kPlace,
  kComputedTorque,
  kGravityPd,
  kDrivePosition,  ///< the drive closes position (and velocity) itself; the host sends target + feedforward
  kDriveVelocity,  ///< the drive closes velocity itself
};

/// Estimator in front of a joint's controller (value of `joints.<name>.observer.type`).
enum class ObserverType : std::uint8_t { kAlphaBeta, kKalman };
/// TOML spelling of each ObserverType, indexed by its value.
inline constexpr std::array<std::string_view, 2> kObserverTypeNames{"alpha_beta", "kalman"};

// The PID options are control::'s own enums and spellings, so the config and the controller
// cannot disagree on what a choice means.
using control::AntiWindup;
using control::DerivativeMode;
using control::kAntiWindupNames;
using control::kDerivativeModeNames;

/// TOML spelling of an enum value ("pid", "kalman", ...).
std::string_view to_string(ControllerType value) noexcept;
std::string_view to_string(ObserverType value) noexcept;
using control::to_string;  // DerivativeMode, AntiWindup

/// `[loop]`: the control thread.
struct LoopConfig {
  double rate_hz = 1000.0;             ///< control rate [Hz], 1..20000
  int priority = 80;                   ///< SCHED_FIFO priority 1..99; 0 = don't ask for real time
  int cpu = -1;                        ///< CPU the control thread is pinned to; -1 = no pinning
  bool lock_memory = true;             ///< mlockall() before the loop starts
  std::uint32_t feedback_timeout_ms = 20;  ///< a joint without feedback this long faults [ms] (cycles at load)
  std::uint32_t overrun_limit = 10;    ///< consecutive overruns before a fault; 0 = count only (warned)
  std::uint32_t tx_blocked_cycles = 10;  ///< consecutive cycles a bus refuses frames before a fault
  std::uint32_t stop_cycles = 3;  ///< cycles of disable frames the stop sequence sends
  std::uint32_t stall_ms = 100;   ///< a control thread whose cycles stop this long is stalled [ms]
  bool require_drive_watchdog = true;  ///< refuse to start when a drive's own timeout is not confirmed
  std::uint32_t reset_timeout_ms = 1000;  ///< a reset re-enables the drives within this long or fails [ms]
};

template <class V, class P>
  requires described_as<P, LoopConfig>
constexpr void describe(V&& v, P& p) {
  v(Param{"rate_hz", number_in(1, 20000, "[Hz]"), "control rate; the period is 1/rate_hz"}, p.rate_hz);
  v(Param{"priority", integer_in(0, 99),
          "SCHED_FIFO priority of the control thread; 0 = don't ask for real-time scheduling"},
    p.priority);
  v(Param{"cpu", integer_in(-1, 1023), "CPU the control thread is pinned to; -1 = no pinning"}, p.cpu);
  v(Param{"lock_memory", boolean(), "mlockall() before starting, so page faults cannot stall the loop"},
    p.lock_memory);
  v(Param{"feedback_timeout_ms", {.kind = ParamKind::kInteger, .min = 1, .max = 100000, .unit = "[ms]"},
          "a joint whose feedback is missing this long faults the loop (rounded up to whole cycles); 20 suits "
          "1 kHz on a real-time host"},
    p.feedback_timeout_ms);
  v(Param{"overrun_limit", integer_in(0, 1000000),
          "N > 0 = fault after N consecutive missed deadlines; 0 = only count them (warned at every start)"},
    p.overrun_limit);
  v(Param{"tx_blocked_cycles", integer_in(1, 1000000),
          "a bus that refuses frames (transmit queue full) this many consecutive cycles faults the loop"},
    p.tx_blocked_cycles);
  v(Param{"stop_cycles", integer_in(1, 1000),
          "on stop, running joints are first brought to rest by their fault reaction (at most fault.disable_ms); "
          "then the control thread sends every drive its disable frames in this many consecutive cycles"},
    p.stop_cycles);
  v(Param{"stall_ms", {.kind = ParamKind::kInteger, .min = 5, .max = 60000, .unit = "[ms]"},
          "a control thread whose cycle counter stands still this long is stalled: the socket thread sends "
          "every drive its disable frames itself and the daemon exits 4"},
    p.stall_ms);
  v(Param{"require_drive_watchdog", boolean(),
          "refuse to start when a drive's own command timeout cannot be set and read back (or, for mit, is "
          "not stated in drive.timeout_ms); false starts anyway and warns at every start"},
    p.require_drive_watchdog);
  v(Param{"reset_timeout_ms", {.kind = ParamKind::kInteger, .min = 10, .max = 60000, .unit = "[ms]"},
          "a reset re-enables the drives that need it; it fails, with the drives disabled again, when they "
          "are not all enabled with fresh feedback within this long"},
    p.reset_timeout_ms);
}

/// Default control socket: $SERVOLOOP_RUNTIME_DIR/servoloopd.sock when that variable is set and
/// not empty, else /run/servoloop/servoloopd.sock.
std::filesystem::path default_socket_path();

/// `[socket]`: the control socket clients connect to.
struct SocketConfig {
  std::filesystem::path path = default_socket_path();  ///< Unix socket path
  std::uint32_t mode = 0660;                           ///< permission bits of the socket file
  std::size_t max_clients = 16;          ///< connected at once; a new one replaces the quietest
  std::uint32_t idle_timeout_ms = 60000;  ///< a client without a request this long is closed [ms]
  std::size_t max_unread_bytes = 262144;  ///< replies a client may leave unread before it is closed
  std::string group;            ///< members may send every request; the socket file is given to it
  std::string read_only_group;  ///< members may send "status" only
  std::uint32_t max_requests_per_s = 2000;  ///< per client; more wait (the client's writes block)
};

/// `[telemetry]`: recording of one record per (decimated) cycle.
struct TelemetryConfig {
  std::filesystem::path csv;          ///< CSV file to write; empty = no CSV
  std::size_t ring_capacity = 16384;  ///< records buffered loop -> writer (rounded up to 2^n)
  std::uint32_t decimation = 1;       ///< record every Nth cycle
};

namespace detail {
bool path_text(std::string_view text);       ///< not empty, no NUL
bool interface_name(std::string_view text);  ///< what Linux dev_valid_name() accepts, plainly
}  // namespace detail

template <class V, class P>
  requires described_as<P, TelemetryConfig>
constexpr void describe(V&& v, P& p) {
  v(Param{"csv", string_of(detail::path_text, "a file path"),
          "CSV file of telemetry records, new on every run (a file already there is renamed aside with its time, "
          "never truncated); relative to the config file's directory", false, "none (no CSV)"},
    p.csv);
  v(Param{"ring_capacity", integer_in(16, 1048576),
          "records buffered between the loop and the writer (rounded up to a power of two)"},
    p.ring_capacity);
  v(Param{"decimation", integer_in(1, 1000000), "record every Nth cycle"}, p.decimation);
}

/// `[buses.<name>]`: one CAN interface.
struct BusConfig {
  std::string name;       ///< the table key, referenced by joints.<name>.bus
  std::string interface;  ///< Linux network interface ("can0", "vcan0")
  bool fd = false;        ///< CAN FD frames enabled
  bool sync = false;      ///< send a CANopen SYNC after each cycle's commands (forced on where a protocol needs it)
  std::uint8_t heartbeat_node_id = 127;  ///< node id of the daemon's CANopen heartbeat on this bus
  std::uint32_t bitrate = 1000000;       ///< nominal (arbitration) bit rate [bit/s]
  std::uint32_t data_bitrate = 0;        ///< CAN FD data phase bit rate [bit/s]; 0 = bitrate
  double max_load_percent = 90.0;        ///< worst-case bus load a config may plan [%]
};

template <class V, class P>
  requires described_as<P, BusConfig>
constexpr void describe(V&& v, P& p) {
  v(Param{"interface",
          string_of(detail::interface_name,
                    "a Linux interface name of 1..15 characters of [A-Za-z0-9_.-], used by one bus only"),
          "network interface of the bus (can0, vcan0)", kRequired},
    p.interface);
  v(Param{"fd", boolean(), "CAN FD frames enabled"}, p.fd);
  v(Param{"sync", boolean(),
          "send a CANopen SYNC (id 0x080) after the cycle's command frames (CiA 402 drives latch RPDOs on it)"},
    p.sync);
  v(Param{"heartbeat_node_id", integer_in(1, 127),
          "node id of the daemon's own CANopen heartbeat (0x700 + id) on a bus with cia402 joints, which their "
          "consumer heartbeat time (1016h) watches; no drive on the bus may use it"},
    p.heartbeat_node_id);
  v(Param{"bitrate", integer_in(10000, 1000000, "one of 10000, 20000, 50000, 100000, 125000, 250000, 500000, 800000, 1000000"),
          "nominal bit rate of the bus, as the interface is set up (ip link ... bitrate); the bus-load planner's "
          "basis [bit/s]"},
    p.bitrate);
  v(Param{"data_bitrate", integer_in(0, 8000000, "0, or one of 1000000, 2000000, 4000000, 5000000, 8000000"),
          "CAN FD data phase bit rate (ip link ... dbitrate; fd = true only); 0: the nominal bit rate [bit/s]", false,
          "0 (= bitrate)"},
    p.data_bitrate);
  v(Param{"max_load_percent", number_in(1, 1000, "[%]"),
          "the most of the bus's time a config may plan for its traffic, worst case (every frame with the most "
          "stuff bits); over it the config is refused with the numbers (docs/can.md \"Bus load\"). Over 100: a "
          "bus that cannot carry its traffic, for simulation only (warned at every start)"},
    p.max_load_percent);
}

/// A state-feedback controller (type "state_feedback", "lqr" or "place") of N joints on the
/// state x = [q_1..q_N, qd_1..qd_N]: tau = tau_ff + K (x_ref - x). lqr and place design K at
/// load time from the continuous model x' = A x + B tau, so a bad design is a config error.
struct StateFeedbackConfig {
  Eigen::MatrixXd gain;    ///< K, N x 2N [N m/rad | N m s/rad]: given, or the design's result
  Eigen::MatrixXd a;       ///< A, 2N x 2N (lqr, place)
  Eigen::MatrixXd b;       ///< B, 2N x N (lqr, place)
  Eigen::MatrixXd q;       ///< state weight, 2N x 2N (lqr)
  Eigen::MatrixXd r;       ///< input weight, N x N (lqr)
  std::vector<std::complex<double>> poles;  ///< closed-loop poles [1/s] (place)
};

/// A model-based controller (type "computed_torque" or "gravity_pd") of N joints whose rigid-body
/// model is a URDF: the joints, in order, are the URDF's moving joints in coordinate order.
struct DynamicsControllerConfig {
  std::filesystem::path urdf;       ///< URDF file, resolved against the config file's directory
  std::vector<double> kp;           ///< per-joint stiffness [1/s^2 for computed_torque; N m/rad for gravity_pd]
  std::vector<double> kd;           ///< per-joint damping [1/s; N m s/rad]
  std::vector<std::string> urdf_joints;  ///< the URDF joint of each joint; empty = the same names
  std::vector<double> gravity{0.0, 0.0, -9.81};  ///< in the URDF base frame [m/s^2]
};

/// A drive-side controller (type "drive_position" or "drive_velocity") of N joints: each drive
/// follows the setpoint with its own loop; the host sends the target, velocity feedforward and a
/// torque feedforward. Its URDF keys (urdf, urdf_joints, gravity) and the drive-side kp, kd per
/// joint are in DynamicsControllerConfig (kp [N m/rad], kd [N m s/rad]; empty = 0 each).
struct DriveSideConfig {
  control::Feedforward feedforward = control::Feedforward::kNone;
  std::vector<double> ki;  ///< per joint, the velocity integrator gain (ODrive) [N m/rad]; empty = 0 each
};

/// `[joints.<name>.controller]` or `[groups.<name>.controller]`.
struct ControllerConfig {
  ControllerType type = ControllerType::kPid;  ///< which controller runs the joint(s)
  control::PidJointOptions pid;                ///< gains when type == kPid (torque_limit_nm: the joint's)
  StateFeedbackConfig state_feedback;          ///< when type is state_feedback, lqr or place
  DynamicsControllerConfig dynamics;           ///< computed_torque, gravity_pd; drive_*: URDF and kp, kd
  DriveSideConfig drive_side;                  ///< when type is drive_position or drive_velocity
};

/// `[joints.<name>.observer]`: position and velocity estimated from the measured position, and
/// fed to the controller instead of the drive's own values.
struct ObserverConfig {
  ObserverType type = ObserverType::kAlphaBeta;
  double alpha = 0.0;        ///< alpha_beta: position gain; 0 = from accel_std and resolution
  double beta = 0.0;         ///< alpha_beta: velocity gain; 0 = from accel_std and resolution
  double accel_std = 100.0;  ///< white acceleration noise [rad/s^2] the model allows
  double resolution = 0.0;   ///< encoder resolution [rad] (quantization noise q^2/12); 0 = the drive's
};

template <class V, class P>
  requires described_as<P, ObserverConfig>
constexpr void describe(V&& v, P& p) {
  v(Param{"type", choice(kObserverTypeNames),
          "\"alpha_beta\" = steady-state alpha-beta tracker; \"kalman\" = Kalman filter on the "
          "constant-velocity model (its gain converges from the prior)",
          kRequired},
    p.type);
  v(Param{"alpha", number_in(0, 2, ""),
          "alpha_beta: position gain; with beta, replaces the gains from accel_std and resolution", false,
          "0 (derived)"},
    p.alpha);
  v(Param{"beta", number_in(0, 2, ""), "alpha_beta: velocity gain (beta/dt per sample)", false, "0 (derived)"},
    p.beta);
  v(Param{"accel_std", number_above(0, "[rad/s^2]"),
          "standard deviation of the white acceleration the model allows (process noise)"},
    p.accel_std);
  v(Param{"resolution", number_at_least(0, "[rad]"),
          "encoder resolution: measurement noise q^2/12; 0 = the drive protocol's position step"},
    p.resolution);
}

/// `[joints.<name>.fault]`: how the joint is brought to rest while a fault is latched, and the
/// joint's own fault conditions beyond its limits.
struct FaultConfig {
  drivers::FaultReaction reaction = drivers::FaultReaction::kDamp;  ///< one of its protocol's reactions
  double damping_nm_s_per_rad = 0.0;  ///< damp: tau = -d v [N m s/rad]; 0 = 10 torque_limit / velocity_limit
  double hold_kp_nm_per_rad = 0.0;    ///< hold: drive-side stiffness [N m/rad]
  double hold_kd_nm_s_per_rad = 0.0;  ///< hold: drive-side damping [N m s/rad]
  std::uint32_t disable_ms = 500;     ///< the drive is disabled this long after the fault at the latest [ms]
  double rest_velocity_rad_s = 0.05;  ///< ... or once |velocity| stays below this for 10 ms [rad/s]
  double brake_decel_rad_s2 = 100.0;  ///< deceleration assumed for braking before a position limit [rad/s^2]
  double following_error_rad = 1.0;   ///< |setpoint - position| bound [rad]; 0 = not checked (warned)
  std::uint32_t following_error_ms = 500;  ///< ... for this long [ms]
  double temperature_limit_c = 100.0;  ///< drive-reported temperature bound [deg C]; 0 = not checked
};

template <class V, class P>
  requires described_as<P, FaultConfig>
constexpr void describe(V&& v, P& p) {
  v(Param{"reaction", choice(drivers::kFaultReactionNames),
          "while a fault is latched: \"damp\" = velocity damping within the torque limit (the drive's own kd for "
          "mit); \"quick_stop\" = the drive's quick stop (cia402); \"hold\" = the drive holds the position where "
          "the fault latched (mit); \"zero_torque\" = the joint coasts; \"disable\" = disable at once"},
    p.reaction);
  v(Param{"damping", number_at_least(0, "[N m s/rad]"), "damp: tau = -damping * velocity, within torque_limit", false,
          "0 (10 torque_limit / velocity_limit)"},
    p.damping_nm_s_per_rad);
  v(Param{"hold_kp", number_at_least(0, "[N m/rad]"), "hold: drive-side stiffness (required > 0 for hold)"},
    p.hold_kp_nm_per_rad);
  v(Param{"hold_kd", number_at_least(0, "[N m s/rad]"), "hold: drive-side damping"}, p.hold_kd_nm_s_per_rad);
  v(Param{"disable_ms", {.kind = ParamKind::kInteger, .min = 0, .max = 60000, .unit = "[ms]"},
          "after the fault the drive is disabled once the joint is at rest, or this long after the fault at the latest"},
    p.disable_ms);
  v(Param{"rest_velocity", number_above(0, "[rad/s]"), "at rest: |velocity| below this on every sample for 10 ms"},
    p.rest_velocity_rad_s);
  v(Param{"brake_decel", number_at_least(0, "[rad/s^2]"),
          "deceleration the reaction achieves: a joint moving toward a position limit faults once its stopping "
          "point p + v|v|/(2 brake_decel) is beyond it; 0 = the position itself is checked (warned)"},
    p.brake_decel_rad_s2);
  v(Param{"following_error", number_at_least(0, "[rad]"),
          "|setpoint - position| above this for following_error_ms faults; 0 = not checked (warned)"},
    p.following_error_rad);
  v(Param{"following_error_ms", {.kind = ParamKind::kInteger, .min = 1, .max = 60000, .unit = "[ms]"},
          "how long the following error may last"},
    p.following_error_ms);
  v(Param{"temperature_limit", number_at_least(0, "[deg C]"),
          "a drive that reports a temperature above this faults (mit replies with status); 0 = not checked"},
    p.temperature_limit_c);
}

/// `[joints.<name>.sim]`: the plant of the joint's simulated drive under `servoloopd --simulate`
/// (servoloop-sim's common --motor keys, same names and units); ignored otherwise. Each key left
/// out is the simulator's default for the protocol. The gear is the drive's gear_ratio.
struct SimConfig {
  std::optional<double> inertia_kg_m2;       ///< rotor inertia, motor side [kg m^2]
  std::optional<double> load_inertia_kg_m2;  ///< inertia rigidly attached at the joint [kg m^2]
  std::optional<double> viscous_nm_s_per_rad;  ///< viscous friction [N m s/rad]
  std::optional<double> coulomb_nm;          ///< Coulomb friction, also the breakaway torque [N m]
  std::optional<double> torque_limit_nm;     ///< plant torque saturation [N m]
  std::optional<double> position_rad;        ///< initial joint position [rad]
  std::optional<double> latency_us;          ///< the drive's reply latency on the simulated wire [us]
};

template <class V, class P>
  requires described_as<P, SimConfig>
constexpr void describe(V&& v, P& p) {
  constexpr std::string_view kDefault = "the protocol's (docs/simulator.md)";
  v(Param{"inertia", number_at_least(0, "[kg m^2]"), "rotor inertia at the motor shaft, reflected through the gear",
          false, kDefault},
    p.inertia_kg_m2);
  v(Param{"load_inertia", number_at_least(0, "[kg m^2]"), "inertia rigidly attached at the joint", false, kDefault},
    p.load_inertia_kg_m2);
  v(Param{"viscous", number_at_least(0, "[N m s/rad]"), "viscous friction", false, kDefault},
    p.viscous_nm_s_per_rad);
  v(Param{"coulomb", number_at_least(0, "[N m]"), "Coulomb friction, also the breakaway (stiction) torque", false,
          kDefault},
    p.coulomb_nm);
  v(Param{"torque_limit", number_above(0, "[N m]"), "saturation of the torque the plant applies", false, kDefault},
    p.torque_limit_nm);
  v(Param{"position", number_in(-1e9, 1e9, "[rad]"), "initial joint position of the simulated drive", false, "0.0"},
    p.position_rad);
  v(Param{"latency", number_in(0, 100000, "[us]"),
          "how long after the drive makes a reply it is ready for the simulated wire", false, kDefault},
    p.latency_us);
}

/// `[joints.<name>]`: one actuated joint, one drive.
struct JointConfig {
  std::string name;                   ///< the table key
  std::string bus;                    ///< name of the BusConfig the drive is on
  const drivers::ProtocolInfo* protocol = nullptr;  ///< drive protocol (a drivers::protocols() row)
  std::uint32_t node_id = 0;          ///< node id on the bus, in the protocol's range, unique per bus
  std::string model;                  ///< drive model as written ("AK80-6"); required where the protocol says
  drivers::DriveSettings drive;       ///< unit mapping (the keys the protocol reads)
  bool drive_timeout_stated = false;  ///< drive.timeout_ms was written in the file (required for mit)
  FaultConfig fault;                  ///< fault reaction and the joint's own fault conditions
  double position_min_rad = -12.5;    ///< lower position limit [rad]
  double position_max_rad = 12.5;     ///< upper position limit [rad]
  double velocity_limit_rad_s = 50.0; ///< |velocity| limit [rad/s]
  double torque_limit_nm = 0.0;       ///< |torque| limit [N m] (required in the file)
  std::optional<double> initial_setpoint_rad;  ///< [rad]; none = hold the position at enable
  ControllerConfig controller;                 ///< the joint's controller (unused when in a group)
  std::optional<control::MotionLimits> trajectory;  ///< setpoint shaping limits; none = used as sent
  std::optional<ObserverConfig> observer;      ///< none = the controller sees the drive's values
  SimConfig sim;                               ///< plant of the simulated drive (--simulate only)
  std::string group;                           ///< the group whose controller runs it; empty = own
  /// The mode and drive-side gains its controller (own or group's) gives its drive.
  drivers::DriveControl drive_control;
};

/// `[groups.<name>]`: one controller for several joints (state feedback across joints).
struct GroupConfig {
  std::string name;                  ///< the table key
  std::vector<std::string> joints;   ///< member joints, in the controller's order
  std::vector<std::size_t> indices;  ///< their joint indices
  ControllerConfig controller;       ///< the group's controller (not "pid")
};

/// A whole, validated configuration.
struct Config {
  std::filesystem::path source_path;  ///< file it came from, or the source name of the text
  LoopConfig loop;
  SocketConfig socket;
  TelemetryConfig telemetry;
  std::vector<BusConfig> buses;       ///< in file order
  std::vector<JointConfig> joints;    ///< in file order; the position is the joint index
  std::vector<GroupConfig> groups;    ///< in file order
  /// Legal but suspicious settings ("FILE:LINE:COL: key.path: message"), for the daemon to log.
  std::vector<std::string> warnings;

  /// The joint called `name`, or nullptr.
  const JointConfig* find_joint(std::string_view name) const noexcept;
  /// The bus called `name`, or nullptr.
  const BusConfig* find_bus(std::string_view name) const noexcept;
};

/// Model names a protocol's codec knows; an empty list accepts any model.
using ModelCatalog = std::function<std::vector<std::string>(const drivers::ProtocolInfo&)>;

/// Optional knobs of parse_config / load_config_file.
struct ParseOptions {
  /// When set, `model` must be one of the names it returns for the joint's protocol (instead of
  /// the names the protocol's row knows).
  ModelCatalog known_models;
  /// Relative socket/CSV paths are resolved against this directory; empty = keep them as written.
  std::filesystem::path base_dir;
};

/// Parses and validates TOML text; throws servoloop::ConfigError listing every problem, one per
/// line ("N errors in SOURCE" first, then "SOURCE:LINE:COL: key.path: message").
Config parse_config(std::string_view toml_text, std::string_view source_name = "<string>",
                    const ParseOptions& options = {});

/// Reads and validates a file; relative paths in it are relative to its directory (unless
/// options.base_dir says otherwise). A missing or unreadable file is a ConfigError naming it.
Config load_config_file(const std::filesystem::path& path, const ParseOptions& options = {});

/// The configuration as JSON with every default filled in; keys mirror the TOML schema, buses and
/// joints are objects in file order, an unbounded integral_limit is null. indent < 0: one line.
std::string to_json(const Config& config, int indent = 2);

/// One documented key of the schema.
struct ConfigKeyInfo {
  std::string path;           ///< "loop.rate_hz", "joints.<name>.controller.kp"
  std::string accepted;       ///< what the validator accepts, as its messages say it
  std::string default_value;  ///< TOML spelling of the default, or "required"
  std::string doc;            ///< meaning and unit
};

/// Every key the validator knows, in document order (tables included, e.g. "loop").
std::vector<ConfigKeyInfo> config_schema();

/// The Markdown reference tables of docs/config.md, generated from config_schema().
std::string config_reference_markdown();

}  // namespace servoloop::daemon
