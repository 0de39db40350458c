// The daemon area: configuration loading/validation (bind_config); more daemon bindings join
// bind_daemon as they are written.
#include <pybind11/complex.h>
#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>
#include <pybind11/stl/filesystem.h>
#include <pybind11/typing.h>

#include <map>

#include "bind.hpp"
#include "servoloop/daemon/config.hpp"

namespace py = pybind11;

namespace servoloop::bindings {

void bind_config(py::module_& m);  // config loader/validator; bind_daemon calls it

namespace {

using namespace servoloop::daemon;

// {"mit": ["AK80-6", ...]} -> the C++ hook; the names are copied so no Python object is kept.
ParseOptions parse_options(const std::optional<std::map<std::string, std::vector<std::string>>>& known_models) {
  ParseOptions options;
  if (known_models) {
    options.known_models = [models = *known_models](Protocol protocol) {
      const auto it = models.find(std::string(to_string(protocol)));
      return it != models.end() ? it->second : std::vector<std::string>{};
    };
  }
  return options;
}

std::string enum_name(std::string_view name) { return std::string(name); }

// A matrix of the config as a read-only numpy view kept alive by its owner, or None when the
// controller type does not use it (left empty by the parser).
template <Eigen::MatrixXd StateFeedbackConfig::*Member>
py::typing::Optional<py::array_t<double>> matrix_or_none(const py::object& self) {
  const Eigen::MatrixXd& m = self.cast<const StateFeedbackConfig&>().*Member;
  if (m.size() == 0) return py::none();
  return py::cast(m, py::return_value_policy::reference_internal, self);
}

void bind_sections(py::module_& m) {
  py::class_<LoopConfig>(m, "LoopConfig", "[loop]: the control thread (read-only)")
      .def_readonly("rate_hz", &LoopConfig::rate_hz, "control rate [Hz]")
      .def_readonly("priority", &LoopConfig::priority, "SCHED_FIFO priority; 0 = no real-time request")
      .def_readonly("cpu", &LoopConfig::cpu, "CPU the control thread is pinned to; -1 = none")
      .def_readonly("lock_memory", &LoopConfig::lock_memory, "mlockall() before starting")
      .def_readonly("watchdog_cycles", &LoopConfig::watchdog_cycles,
                    "consecutive cycles without feedback before a fault")
      .def_readonly("overrun_limit", &LoopConfig::overrun_limit,
                    "consecutive overruns before a fault; 0 = count only")
      .def_readonly("tx_blocked_cycles", &LoopConfig::tx_blocked_cycles,
                    "consecutive cycles a bus refuses frames before a fault");

  py::class_<SocketConfig>(m, "SocketConfig", "[socket]: the control socket (read-only)")
      .def_readonly("path", &SocketConfig::path, "Unix socket path")
      .def_readonly("mode", &SocketConfig::mode, "permission bits of the socket file (int, e.g. 0o660)");

  py::class_<TelemetryConfig>(m, "TelemetryConfig", "[telemetry]: per-cycle records (read-only)")
      .def_property_readonly(
          "csv",
          [](const TelemetryConfig& t) -> std::optional<std::filesystem::path> {
            if (t.csv.empty()) return std::nullopt;
            return t.csv;
          },
          "CSV file path, or None when no CSV is written")
      .def_readonly("ring_capacity", &TelemetryConfig::ring_capacity, "records buffered loop -> writer")
      .def_readonly("decimation", &TelemetryConfig::decimation, "record every Nth cycle");

  py::class_<BusConfig>(m, "BusConfig", "[buses.<name>]: one CAN interface (read-only)")
      .def_readonly("name", &BusConfig::name, "bus name (the table key)")
      .def_readonly("interface", &BusConfig::interface, "Linux network interface")
      .def_readonly("fd", &BusConfig::fd, "CAN FD enabled")
      .def_readonly("sync", &BusConfig::sync, "a CANopen SYNC follows each cycle's command frames")
      .def("__repr__", [](const BusConfig& b) {
        return "BusConfig(name=" + std::string(py::repr(py::str(b.name))) + ", interface=" +
               std::string(py::repr(py::str(b.interface))) + ")";
      });

  py::class_<PidConfig>(m, "PidConfig", "2-DOF PID gains of a joint controller (read-only)")
      .def_readonly("kp", &PidConfig::kp, "proportional gain [N m/rad]")
      .def_readonly("ki", &PidConfig::ki, "integral gain [N m/(rad s)]")
      .def_readonly("kd", &PidConfig::kd, "derivative gain [N m s/rad]")
      .def_readonly("tf", &PidConfig::tf, "derivative filter time constant [s]; 0 = unfiltered")
      .def_property_readonly("derivative", [](const PidConfig& p) { return enum_name(to_string(p.derivative)); },
                             "'filtered', 'moving_average' or 'measured'")
      .def_readonly("derivative_window", &PidConfig::derivative_window,
                    "samples averaged when derivative == 'moving_average'")
      .def_property_readonly("anti_windup", [](const PidConfig& p) { return enum_name(to_string(p.anti_windup)); },
                             "'none', 'clamp' or 'back_calculation'")
      .def_readonly("tt", &PidConfig::tt, "back-calculation tracking time [s]; 0 = automatic")
      .def_readonly("integral_limit", &PidConfig::integral_limit, "bound on |I| [N m]; inf = unbounded")
      .def_readonly("b", &PidConfig::b, "setpoint weight of the P term")
      .def_readonly("c", &PidConfig::c, "setpoint weight of the D term")
      .def_readonly("torque_rate_limit", &PidConfig::torque_rate_limit,
                    "bound on |d torque/dt| [N m/s]; inf = unbounded")
      .def_readonly("deadband", &PidConfig::deadband, "dead zone on the position error [rad]")
      .def_readonly("continuous", &PidConfig::continuous,
                    "continuous joint: position errors wrapped to [-pi, pi]");

  py::class_<DriveConfig>(m, "DriveConfig", "[joints.<name>.drive]: drive units -> joint units (read-only)")
      .def_readonly("gear_ratio", &DriveConfig::gear_ratio, "motor turns per joint turn")
      .def_readonly("increments_per_rev", &DriveConfig::increments_per_rev,
                    "cia402: position increments per motor turn (608Fh)")
      .def_readonly("rated_torque", &DriveConfig::rated_torque, "cia402: motor rated torque 6076h [N m]")
      .def_readonly("heartbeat_ms", &DriveConfig::heartbeat_ms, "cia402: heartbeat period asked of the node [ms]");

  py::class_<TrajectoryConfig>(m, "TrajectoryConfig",
                               "[joints.<name>.trajectory]: jerk-limited setpoint filter limits (read-only)")
      .def_readonly("max_velocity", &TrajectoryConfig::max_velocity, "[rad/s]")
      .def_readonly("max_acceleration", &TrajectoryConfig::max_acceleration, "[rad/s^2]")
      .def_readonly("max_jerk", &TrajectoryConfig::max_jerk, "[rad/s^3]");

  py::class_<ObserverConfig>(m, "ObserverConfig",
                             "[joints.<name>.observer]: estimator in front of the controller (read-only)")
      .def_property_readonly("type", [](const ObserverConfig& o) { return enum_name(to_string(o.type)); },
                             "'alpha_beta' or 'kalman'")
      .def_readonly("alpha", &ObserverConfig::alpha, "alpha_beta position gain; 0 = from accel_std and resolution")
      .def_readonly("beta", &ObserverConfig::beta, "alpha_beta velocity gain; 0 = from accel_std and resolution")
      .def_readonly("accel_std", &ObserverConfig::accel_std, "white acceleration noise of the model [rad/s^2]")
      .def_readonly("resolution", &ObserverConfig::resolution,
                    "encoder resolution [rad] (quantization noise q^2/12); 0 = the drive's");

  py::class_<StateFeedbackConfig>(
      m, "StateFeedbackConfig",
      "tau = tau_ff + K (x_ref - x) on x = [positions, velocities] (read-only); lqr and place designed K at load")
      .def_property_readonly("gain", matrix_or_none<&StateFeedbackConfig::gain>,
                             "K, N x 2N [N m/rad | N m s/rad] (numpy, read-only)")
      .def_property_readonly("a", matrix_or_none<&StateFeedbackConfig::a>,
                             "model A, 2N x 2N (lqr, place); None for state_feedback")
      .def_property_readonly("b", matrix_or_none<&StateFeedbackConfig::b>,
                             "model B, 2N x N [1/(kg m^2)] (lqr, place); None for state_feedback")
      .def_property_readonly("q", matrix_or_none<&StateFeedbackConfig::q>, "state weight, 2N x 2N (lqr); else None")
      .def_property_readonly("r", matrix_or_none<&StateFeedbackConfig::r>, "input weight, N x N (lqr); else None")
      .def_property_readonly(
          "poles",
          [](const StateFeedbackConfig& f) -> std::optional<std::vector<std::complex<double>>> {
            if (f.poles.empty()) return std::nullopt;
            return f.poles;
          },
          "closed-loop poles [1/s] as complex numbers (place); else None");

  py::class_<ControllerConfig>(m, "ControllerConfig", "[joints.<name>.controller] or [groups.<name>.controller] (read-only)")
      .def_property_readonly("type", [](const ControllerConfig& c) { return enum_name(to_string(c.type)); },
                             "'pid', 'state_feedback', 'lqr' or 'place'")
      .def_readonly("pid", &ControllerConfig::pid, "PID gains when type == 'pid'")
      .def_property_readonly(
          "state_feedback",
          [](const py::object& self) -> py::typing::Optional<StateFeedbackConfig> {
            const auto& c = self.cast<const ControllerConfig&>();
            const bool feedback = c.type == ControllerType::kStateFeedback || c.type == ControllerType::kLqr ||
                                  c.type == ControllerType::kPlace;
            if (!feedback) return py::none();
            return py::cast(c.state_feedback, py::return_value_policy::reference_internal, self);
          },
          "the state-feedback law when type is 'state_feedback', 'lqr' or 'place'; else None");

  py::class_<JointConfig>(m, "JointConfig", "[joints.<name>]: one joint and its drive (read-only)")
      .def_readonly("name", &JointConfig::name, "joint name (the table key)")
      .def_readonly("bus", &JointConfig::bus, "name of the bus the drive is on")
      .def_property_readonly("protocol", [](const JointConfig& j) { return enum_name(to_string(j.protocol)); },
                             "drive protocol: 'mit', 'odrive' or 'cia402'")
      .def_readonly("node_id", &JointConfig::node_id, "node id on the bus")
      .def_readonly("model", &JointConfig::model, "drive model as written, e.g. 'AK80-6'")
      .def_readonly("drive", &JointConfig::drive, "unit mapping of odrive and cia402 drives")
      .def_readonly("position_min_rad", &JointConfig::position_min_rad, "lower position limit [rad]")
      .def_readonly("position_max_rad", &JointConfig::position_max_rad, "upper position limit [rad]")
      .def_readonly("velocity_limit_rad_s", &JointConfig::velocity_limit_rad_s, "|velocity| limit [rad/s]")
      .def_readonly("torque_limit_nm", &JointConfig::torque_limit_nm, "|torque| limit [N m]")
      .def_readonly("initial_setpoint_rad", &JointConfig::initial_setpoint_rad,
                    "setpoint at enable [rad]; None = hold the position measured at enable")
      .def_readonly("controller", &JointConfig::controller, "the joint's controller (unused when in a group)")
      .def_readonly("trajectory", &JointConfig::trajectory,
                    "TrajectoryConfig, or None when setpoints are used as sent")
      .def_readonly("observer", &JointConfig::observer,
                    "ObserverConfig, or None when the controller sees the drive's values")
      .def_property_readonly(
          "group",
          [](const JointConfig& j) -> std::optional<std::string> {
            if (j.group.empty()) return std::nullopt;
            return j.group;
          },
          "name of the group whose controller runs the joint, or None")
      .def("__repr__", [](const JointConfig& j) {
        return "JointConfig(name=" + std::string(py::repr(py::str(j.name))) + ", bus=" +
               std::string(py::repr(py::str(j.bus))) + ", node_id=" + std::to_string(j.node_id) + ")";
      });

  py::class_<GroupConfig>(m, "GroupConfig", "[groups.<name>]: one controller for several joints (read-only)")
      .def_readonly("name", &GroupConfig::name, "group name (the table key)")
      .def_readonly("joints", &GroupConfig::joints, "member joint names, in the controller's state order")
      .def_readonly("indices", &GroupConfig::indices, "their joint indices (positions in Config.joints)")
      .def_readonly("controller", &GroupConfig::controller, "the group's controller (not 'pid')")
      .def("__repr__", [](const GroupConfig& g) {
        return "GroupConfig(name=" + std::string(py::repr(py::str(g.name))) + ", joints=" +
               std::string(py::repr(py::cast(g.joints))) + ")";
      });
}

void bind_document(py::module_& m) {
  py::class_<Config>(m, "Config", "A validated servoloopd configuration (read-only)")
      .def_readonly("source_path", &Config::source_path, "file it was loaded from, or the source name")
      .def_readonly("loop", &Config::loop)
      .def_readonly("socket", &Config::socket)
      .def_readonly("telemetry", &Config::telemetry)
      .def_readonly("buses", &Config::buses, "list of BusConfig, in file order")
      .def_readonly("joints", &Config::joints, "list of JointConfig, in file order (= joint index)")
      .def_readonly("groups", &Config::groups, "list of GroupConfig, in file order")
      .def_readonly("warnings", &Config::warnings, "legal but suspicious settings, one message each")
      .def("find_joint", &Config::find_joint, py::arg("name"), py::return_value_policy::reference_internal,
           "the JointConfig called name, or None")
      .def("find_bus", &Config::find_bus, py::arg("name"), py::return_value_policy::reference_internal,
           "the BusConfig called name, or None")
      .def("to_json", &to_json, py::arg("indent") = 2,
           "normalized JSON, every default filled in; unbounded integral_limit is null")
      .def(
          "to_dict",
          [](const Config& c) { return py::module_::import("json").attr("loads")(to_json(c, -1)); },
          "to_json() as a dict (keys mirror the TOML file; unbounded integral_limit is None)")
      .def("__repr__", [](const Config& c) {
        return "Config(source_path=" + std::string(py::repr(py::str(c.source_path.string()))) +
               ", buses=" + std::to_string(c.buses.size()) + ", joints=" + std::to_string(c.joints.size()) + ")";
      });
}

}  // namespace

void bind_config(py::module_& m) {
  bind_sections(m);
  bind_document(m);
  using KnownModels = std::optional<std::map<std::string, std::vector<std::string>>>;
  m.def(
      "parse_config",
      [](std::string_view text, std::string_view source_name, const KnownModels& known_models) {
        return parse_config(text, source_name, parse_options(known_models));
      },
      py::arg("text"), py::arg("source_name") = "<string>", py::kw_only(), py::arg("known_models") = py::none(),
      "Parse and validate TOML text; raises ConfigError listing every problem. known_models: "
      "{protocol: [model, ...]} restricts joints.<name>.model.");
  m.def(
      "load_config",
      [](const std::filesystem::path& path, const KnownModels& known_models) {
        return load_config_file(path, parse_options(known_models));
      },
      py::arg("path"), py::kw_only(), py::arg("known_models") = py::none(),
      "Load and validate a config file (relative paths in it are relative to its directory); raises "
      "ConfigError.");
  m.def(
      "config_schema",
      [] {
        py::list out;
        for (const ConfigKeyInfo& k : config_schema()) {
          out.append(py::dict(py::arg("path") = k.path, py::arg("accepted") = k.accepted,
                              py::arg("default") = k.default_value, py::arg("doc") = k.doc));
        }
        return out;
      },
      "Every config key: list of dicts with path, accepted, default, doc");
  m.def("config_reference_markdown", &config_reference_markdown,
        "The key reference tables of docs/config.md, generated from the schema");
  m.def("default_socket_path", &default_socket_path,
        "$SERVOLOOP_RUNTIME_DIR/servoloopd.sock, else /run/servoloop/servoloopd.sock");
}

void bind_daemon(py::module_& m) { bind_config(m); }

}  // namespace servoloop::bindings
