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

#include "servoloop/control/pid.hpp"

namespace servoloop::daemon {

/// Drive protocol of a joint (value of `joints.<name>.protocol`).
enum class Protocol : std::uint8_t { kMit, kOdrive, kCia402 };
/// TOML spelling of each Protocol, indexed by its value.
inline constexpr std::array<std::string_view, 3> kProtocolNames{"mit", "odrive", "cia402"};

/// Controller kind of a joint or group (value of `controller.type`).
enum class ControllerType : std::uint8_t { kPid, kStateFeedback, kLqr, kPlace, kComputedTorque, kGravityPd };
/// TOML spelling of each ControllerType, indexed by its value.
inline constexpr std::array<std::string_view, 6> kControllerTypeNames{"pid",   "state_feedback",  "lqr",
                                                                      "place", "computed_torque", "gravity_pd"};

/// Estimator in front of a joint's controller (value of `joints.<name>.observer.type`).
enum class ObserverType : std::uint8_t { kAlphaBeta, kKalman };
/// TOML spelling of each ObserverType, indexed by its value.
inline constexpr std::array<std::string_view, 2> kObserverTypeNames{"alpha_beta", "kalman"};

// The PID options are control::'s own enums (parse/to_string in control/pid.hpp), so the config
// and the controller cannot disagree on what a choice means.
using control::AntiWindup;
using control::DerivativeMode;
/// TOML spelling of each DerivativeMode, indexed by its value (== control::to_string()).
inline constexpr std::array<std::string_view, 3> kDerivativeModeNames{"filtered", "moving_average",
                                                                      "measured"};
/// TOML spelling of each AntiWindup, indexed by its value (== control::to_string()).
inline constexpr std::array<std::string_view, 3> kAntiWindupNames{"none", "clamp",
                                                                  "back_calculation"};

/// TOML spelling of an enum value ("mit", "pid", "measured", "clamp", ...).
std::string_view to_string(Protocol value) noexcept;
std::string_view to_string(ControllerType value) noexcept;
std::string_view to_string(ObserverType value) noexcept;
using control::to_string;  // DerivativeMode, AntiWindup

/// `[loop]`: the control thread.
struct LoopConfig {
  double rate_hz = 1000.0;             ///< control rate [Hz], 1..20000
  int priority = 80;                   ///< SCHED_FIFO priority 1..99; 0 = don't ask for real time
  int cpu = -1;                        ///< CPU the control thread is pinned to; -1 = no pinning
  bool lock_memory = true;             ///< mlockall() before the loop starts
  std::uint32_t watchdog_cycles = 50;  ///< consecutive cycles without feedback before a fault
  std::uint32_t overrun_limit = 0;     ///< consecutive overruns before a fault; 0 = count only
  std::uint32_t tx_blocked_cycles = 10;  ///< consecutive cycles a bus refuses frames before a fault
};

/// Default control socket: $SERVOLOOP_RUNTIME_DIR/servoloopd.sock when that variable is set and
/// not empty, else /run/servoloop/servoloopd.sock.
std::filesystem::path default_socket_path();

/// `[socket]`: the control socket clients connect to.
struct SocketConfig {
  std::filesystem::path path = default_socket_path();  ///< Unix socket path
  std::uint32_t mode = 0660;                           ///< permission bits of the socket file
};

/// `[telemetry]`: recording of one record per (decimated) cycle.
struct TelemetryConfig {
  std::filesystem::path csv;          ///< CSV file to write; empty = no CSV
  std::size_t ring_capacity = 16384;  ///< records buffered loop -> writer (rounded up to 2^n)
  std::uint32_t decimation = 1;       ///< record every Nth cycle
};

/// `[buses.<name>]`: one CAN interface.
struct BusConfig {
  std::string name;       ///< the table key, referenced by joints.<name>.bus
  std::string interface;  ///< Linux network interface ("can0", "vcan0")
  bool fd = false;        ///< CAN FD frames enabled
  bool sync = false;      ///< send a CANopen SYNC after each cycle's commands (CiA 402 drives need it)
};

/// `[joints.<name>.controller]` when type = "pid": a 2-DOF PID producing torque [N m].
struct PidConfig {
  double kp = 0.0;  ///< proportional gain [N m/rad]
  double ki = 0.0;  ///< integral gain [N m/(rad s)]
  double kd = 0.0;  ///< derivative gain [N m s/rad]
  double tf = 0.0;  ///< derivative filter time constant [s]; 0 = unfiltered
  DerivativeMode derivative = DerivativeMode::kMeasured;  ///< source of the D term
  std::uint32_t derivative_window = 3;  ///< samples averaged by derivative = "moving_average"
  AntiWindup anti_windup = AntiWindup::kClamp;                ///< integrator protection
  double tt = 0.0;  ///< back-calculation tracking time [s]; 0 = automatic
  double integral_limit = std::numeric_limits<double>::infinity();  ///< bound on |I| [N m]
  double b = 1.0;   ///< setpoint weight of the P term
  double c = 0.0;   ///< setpoint weight of the D term
  double torque_rate_limit = std::numeric_limits<double>::infinity();  ///< bound on |du/dt| [N m/s]
  double deadband = 0.0;    ///< dead zone on the position error [rad]
  bool continuous = false;  ///< continuous joint: position errors wrapped to [-pi, pi]
};

/// `[joints.<name>.drive]`: how the drive's own units map to the joint (ODrive, CiA 402). The
/// daemon's controllers command torque: ODrive torque control, CiA 402 cyclic synchronous torque.
struct DriveConfig {
  double gear_ratio = 1.0;              ///< motor turns per joint turn
  double increments_per_rev = 65536.0;  ///< cia402: position increments per motor turn (608Fh)
  double rated_torque = 1.0;            ///< cia402: motor rated torque 6076h [N m] (torque is in per mille of it)
  std::uint32_t heartbeat_ms = 100;     ///< cia402: heartbeat the node is told to produce (1017h) [ms]
};

/// `[joints.<name>.trajectory]`: the client's position setpoint becomes a target reached through
/// a jerk-limited setpoint filter that never exceeds these limits.
struct TrajectoryConfig {
  double max_velocity = 0.0;      ///< [rad/s]
  double max_acceleration = 0.0;  ///< [rad/s^2]
  double max_jerk = 0.0;          ///< [rad/s^3]
};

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

/// `[joints.<name>.controller]` or `[groups.<name>.controller]`.
struct ControllerConfig {
  ControllerType type = ControllerType::kPid;  ///< which controller runs the joint(s)
  PidConfig pid;                               ///< gains when type == kPid
  StateFeedbackConfig state_feedback;          ///< when type is state_feedback, lqr or place
  DynamicsControllerConfig dynamics;           ///< when type is computed_torque or gravity_pd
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

/// `[joints.<name>]`: one actuated joint, one drive.
struct JointConfig {
  std::string name;                   ///< the table key
  std::string bus;                    ///< name of the BusConfig the drive is on
  Protocol protocol = Protocol::kMit; ///< drive protocol
  std::uint32_t node_id = 0;          ///< node id on the bus (1..127 for mit), unique per bus
  std::string model;                  ///< drive model as written ("AK80-6"); required for mit
  DriveConfig drive;                  ///< unit mapping of odrive and cia402 drives
  double position_min_rad = -12.5;    ///< lower position limit [rad]
  double position_max_rad = 12.5;     ///< upper position limit [rad]
  double velocity_limit_rad_s = 50.0; ///< |velocity| limit [rad/s]
  double torque_limit_nm = 0.0;       ///< |torque| limit [N m] (required in the file)
  std::optional<double> initial_setpoint_rad;  ///< [rad]; none = hold the position at enable
  ControllerConfig controller;                 ///< the joint's controller (unused when in a group)
  std::optional<TrajectoryConfig> trajectory;  ///< none = setpoints are used as sent
  std::optional<ObserverConfig> observer;      ///< none = the controller sees the drive's values
  std::string group;                           ///< the group whose controller runs it; empty = own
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
using ModelCatalog = std::function<std::vector<std::string>(Protocol)>;

/// Optional knobs of parse_config / load_config_file.
struct ParseOptions {
  /// When set, `model` must be one of the names it returns for the joint's protocol.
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
