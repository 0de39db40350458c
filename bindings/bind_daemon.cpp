// The daemon area: configuration loading/validation (bind_config); more daemon bindings join
// bind_daemon as they are written.
#include <pybind11/complex.h>
#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>
#include <pybind11/stl/filesystem.h>
#include <pybind11/typing.h>

#include <cmath>
#include <deque>
#include <map>
#include <type_traits>
#include <utility>

#include "bind.hpp"
#include "servoloop/can/bus_load.hpp"
#include "servoloop/daemon/bus_plan.hpp"
#include "servoloop/daemon/config.hpp"

namespace py = pybind11;

namespace servoloop::bindings {

void bind_config(py::module_& m);  // config loader/validator; bind_daemon calls it

namespace {

using namespace servoloop::daemon;

// {"<protocol>": ["<model>", ...]} -> the C++ hook; the names are copied so no Python object is kept.
ParseOptions parse_options(const std::optional<std::map<std::string, std::vector<std::string>>>& known_models) {
  ParseOptions options;
  if (known_models) {
    options.known_models = [models = *known_models](const drivers::ProtocolInfo& protocol) {
      const auto it = models.find(std::string(protocol.name));
      return it != models.end() ? it->second : std::vector<std::string>{};
    };
  }
  return options;
}

std::string enum_name(std::string_view name) { return std::string(name); }

// The Python type of a described field: an enum by its name, an empty path as None.
template <class F>
using PythonOf = std::conditional_t<std::is_enum_v<F>, std::string,
                                    std::conditional_t<std::is_same_v<F, std::filesystem::path>,
                                                       std::optional<std::filesystem::path>, F>>;

template <class F>
PythonOf<F> to_python(const Param& p, const F& field) {
  if constexpr (std::is_enum_v<F>) {
    return std::string(p.rule.choices[static_cast<std::size_t>(field)]);
  } else if constexpr (std::is_same_v<F, std::filesystem::path>) {
    return field.empty() ? std::nullopt : std::optional<std::filesystem::path>(field);
  } else {
    return field;
  }
}

// Docstrings must outlive the module's definition: keep them here.
const char* keep(std::string text) {
  static std::deque<std::string> texts;
  return texts.emplace_back(std::move(text)).c_str();
}

// One read-only attribute per described field, named by its key and typed by its field: the
// Python view of a struct comes from the same describe() as its TOML keys, JSON and docs.
template <Described T, class Class>
Class& def_described(Class& cls) {
  T probe{};
  describe(
      [&cls](const Param& p, const auto& probe_field) {
        using F = std::remove_cvref_t<decltype(probe_field)>;
        const std::string_view name = p.name;  // a literal in describe(): NUL-terminated, static
        std::string doc(p.doc);
        if (!p.rule.unit.empty()) doc.append(" ").append(p.rule.unit);
        cls.def_property_readonly(
            name.data(),
            [name](const T& self) {
              PythonOf<F> out{};
              describe(
                  [&](const Param& q, const auto& field) {
                    if constexpr (std::is_same_v<std::remove_cvref_t<decltype(field)>, F>) {
                      if (q.name == name) out = to_python(q, field);
                    }
                  },
                  self);
              return out;
            },
            keep(std::move(doc)));
      },
      std::as_const(probe));
  return cls;
}

// A matrix of the config as a read-only numpy view kept alive by its owner, or None when the
// controller type does not use it (left empty by the parser).
template <Eigen::MatrixXd StateFeedbackConfig::*Member>
py::typing::Optional<py::array_t<double>> matrix_or_none(const py::object& self) {
  const Eigen::MatrixXd& m = self.cast<const StateFeedbackConfig&>().*Member;
  if (m.size() == 0) return py::none();
  return py::cast(m, py::return_value_policy::reference_internal, self);
}

void bind_sections(py::module_& m) {
  py::class_<LoopConfig> loop(m, "LoopConfig", "[loop]: the control thread (read-only)");
  def_described<LoopConfig>(loop);

  py::class_<SocketConfig>(m, "SocketConfig", "[socket]: the control socket (read-only)")
      .def_readonly("path", &SocketConfig::path, "Unix socket path")
      .def_readonly("mode", &SocketConfig::mode, "permission bits of the socket file (int, e.g. 0o660)");

  py::class_<TelemetryConfig> telemetry(m, "TelemetryConfig", "[telemetry]: per-cycle records (read-only)");
  def_described<TelemetryConfig>(telemetry);

  py::class_<BusConfig> bus(m, "BusConfig", "[buses.<name>]: one CAN interface (read-only)");
  bus.def_readonly("name", &BusConfig::name, "bus name (the table key)");
  def_described<BusConfig>(bus).def("__repr__", [](const BusConfig& b) {
    return "BusConfig(name=" + std::string(py::repr(py::str(b.name))) + ", interface=" +
           std::string(py::repr(py::str(b.interface))) + ")";
  });

  py::class_<control::PidJointOptions> pid(m, "PidJointOptions",
                                           "2-DOF PID of a joint controller (C++ control::PidJointOptions, read-only)");
  def_described<control::PidJointOptions>(pid);

  py::class_<drivers::DriveSettings> drive(m, "DriveSettings",
                                           "[joints.<name>.drive]: drive units -> joint units (read-only)");
  def_described<drivers::DriveSettings>(drive);

  py::class_<ObserverConfig> observer(m, "ObserverConfig",
                                      "[joints.<name>.observer]: estimator in front of the controller (read-only)");
  def_described<ObserverConfig>(observer);

  py::class_<FaultConfig> fault(m, "FaultConfig",
                                "[joints.<name>.fault]: fault reaction and the joint's own fault conditions (read-only)");
  def_described<FaultConfig>(fault);

  py::class_<SimConfig> sim(m, "SimConfig",
                            "[joints.<name>.sim]: plant of the simulated drive under servoloopd --simulate; "
                            "None = the protocol's default (read-only)");
  def_described<SimConfig>(sim);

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
                             "'pid', 'state_feedback', 'lqr', 'place', 'computed_torque', 'gravity_pd', 'drive_position' or "
                             "'drive_velocity'")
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
      .def_property_readonly("protocol", [](const JointConfig& j) { return enum_name(j.protocol->name); },
                             "drive protocol (a name of servoloop._core.protocol_names())")
      .def_readonly("node_id", &JointConfig::node_id, "node id on the bus")
      .def_readonly("model", &JointConfig::model, "drive model as written, e.g. 'AK80-6'")
      .def_readonly("drive", &JointConfig::drive, "unit mapping of the drive (the keys its protocol reads)")
      .def_readonly("position_min_rad", &JointConfig::position_min_rad, "lower position limit [rad]")
      .def_readonly("position_max_rad", &JointConfig::position_max_rad, "upper position limit [rad]")
      .def_readonly("velocity_limit_rad_s", &JointConfig::velocity_limit_rad_s, "|velocity| limit [rad/s]")
      .def_readonly("torque_limit_nm", &JointConfig::torque_limit_nm, "|torque| limit [N m]")
      .def_readonly("initial_setpoint_rad", &JointConfig::initial_setpoint_rad,
                    "setpoint at enable [rad]; None = hold the position measured at enable")
      .def_readonly("controller", &JointConfig::controller, "the joint's controller (unused when in a group)")
      .def_readonly("trajectory", &JointConfig::trajectory,
                    "MotionLimits of the setpoint shaper [rad/s, rad/s^2, rad/s^3], or None when setpoints are used as sent")
      .def_readonly("observer", &JointConfig::observer,
                    "ObserverConfig, or None when the controller sees the drive's values")
      .def_readonly("fault", &JointConfig::fault, "FaultConfig: what the joint does while a fault is latched")
      .def_readonly("sim", &JointConfig::sim,
                    "SimConfig: plant of the joint's simulated drive (servoloopd --simulate only)")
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

// The bus-load plans of every bus, in file order (what `servoloopd --check` prints).
std::vector<BusPlan> bus_plans(const Config& c) {
  std::vector<BusPlan> plans;
  for (const BusConfig& b : c.buses) plans.push_back(plan_bus(c, b));
  return plans;
}

py::dict frame_bits_dict(const can::FrameShape& shape, bool worst_case) {
  const can::FrameBits bits = can::frame_bits(shape, worst_case);
  return py::dict(py::arg("nominal") = bits.nominal, py::arg("data") = bits.data);
}

// One BusPlan as plain Python values (JSON-ready), named as in C++ (BusPlan, BitRates,
// PlannedFrame with its FrameShape flattened, BusLoad) plus the bus's max_load_percent.
py::dict bus_plan_dict(const BusPlan& p, const BusConfig& bus) {
  py::list frames;
  for (const can::PlannedFrame& f : p.frames) {
    frames.append(py::dict(py::arg("what") = f.what, py::arg("extended") = f.shape.extended,
                           py::arg("fd") = f.shape.fd, py::arg("brs") = f.shape.brs,
                           py::arg("len") = static_cast<int>(f.shape.len), py::arg("per_cycle") = f.per_cycle,
                           py::arg("per_second") = f.per_second,
                           py::arg("bits_nominal") = frame_bits_dict(f.shape, false),
                           py::arg("bits_worst") = frame_bits_dict(f.shape, true)));
  }
  return py::dict(py::arg("bus") = p.bus, py::arg("bitrate") = std::llround(p.rates.bitrate),
                  py::arg("data_bitrate") = std::llround(p.rates.data_bitrate),
                  py::arg("max_load_percent") = bus.max_load_percent, py::arg("joints") = p.joints,
                  py::arg("frames") = frames, py::arg("cycle_time_nominal_s") = p.load.cycle_time_nominal_s,
                  py::arg("cycle_time_worst_s") = p.load.cycle_time_worst_s,
                  py::arg("load_nominal") = p.load.load_nominal, py::arg("load_worst") = p.load.load_worst);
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
      .def(
          "bus_plans",
          [](const Config& c) {
            py::list out;
            const std::vector<BusPlan> plans = bus_plans(c);
            for (std::size_t i = 0; i < plans.size(); ++i) out.append(bus_plan_dict(plans[i], c.buses[i]));
            return out;
          },
          "the bus-load plan of each bus, in file order: list of dicts with bus, bitrate, data_bitrate [bit/s], "
          "max_load_percent, joints, frames (what, extended, fd, brs, len, per_cycle, per_second, bits_nominal "
          "and bits_worst = frame_bits without / with the most stuff bits as {nominal, data}), "
          "cycle_time_nominal_s, cycle_time_worst_s [s], load_nominal, load_worst (fractions, 1 = full)")
      .def(
          "bus_plan_table", [](const Config& c) { return bus_plan_table(bus_plans(c), c.loop.rate_hz); },
          "the bus-load plans as the text table `servoloopd --check` prints, one block per bus")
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
  m.def(
      "protocol_names",
      [] {
        const auto names = drivers::protocol_names();
        return std::vector<std::string>(names.begin(), names.end());
      },
      "The drive protocols a joint may name (joints.<name>.protocol), in table order");
  m.def(
      "protocol_models",
      [](std::string_view protocol) -> std::optional<std::vector<std::string>> {
        const drivers::ProtocolInfo* p = drivers::find_protocol(protocol);
        if (p == nullptr) return std::nullopt;
        const auto names = p->models();
        return std::vector<std::string>(names.begin(), names.end());
      },
      py::arg("protocol"),
      "The model names a protocol's codec knows ([] = any model); None for an unknown protocol");
  m.def("default_socket_path", &default_socket_path,
        "$SERVOLOOP_RUNTIME_DIR/servoloopd.sock, else /run/servoloop/servoloopd.sock");
}

void bind_daemon(py::module_& m) { bind_config(m); }

}  // namespace servoloop::bindings
