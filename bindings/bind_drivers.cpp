// Drivers area: the MIT-mode codec for Python (frame crafting in tests and tools, decoding logs).
// Thin: every function forwards to servoloop::drivers::mit or MitDrive; frames are bytes.
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <array>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "bind.hpp"
#include "servoloop/core/error.hpp"
#include "servoloop/drivers/mit_codec.hpp"
#include "servoloop/drivers/mit_drive.hpp"

namespace py = pybind11;

namespace servoloop::bindings {

namespace {

namespace mit = drivers::mit;

mit::MitLimits limits_or_throw(const std::string& model) {
  if (const auto l = mit::model_limits(model)) return *l;
  std::string known;
  for (const auto name : mit::known_models()) known += (known.empty() ? "" : ", ") + std::string(name);
  throw ConfigError("unknown MIT model '" + model + "' (accepted: " + known + ")");
}

py::bytes to_bytes(std::span<const std::uint8_t> data) {
  return py::bytes(reinterpret_cast<const char*>(data.data()), data.size());
}

std::vector<std::uint8_t> from_bytes(const py::bytes& data) {
  const std::string s = data;
  return {s.begin(), s.end()};
}

py::bytes special(mit::MitSpecial s) {
  std::array<std::uint8_t, mit::kCommandLength> out{};
  mit::encode_special(s, out);
  return to_bytes(out);
}

py::dict limits_dict(const mit::MitLimits& l) {
  py::dict d;
  d["p_min"] = l.p_min;
  d["p_max"] = l.p_max;
  d["v_min"] = l.v_min;
  d["v_max"] = l.v_max;
  d["kp_min"] = l.kp_min;
  d["kp_max"] = l.kp_max;
  d["kd_min"] = l.kd_min;
  d["kd_max"] = l.kd_max;
  d["t_min"] = l.t_min;
  d["t_max"] = l.t_max;
  return d;
}

py::bytes encode_command(const std::string& model, std::uint32_t node_id, double position, double velocity,
                         double kp, double kd, double torque) {
  drivers::MitDriveParams params;
  params.node_id = node_id;
  params.limits = limits_or_throw(model);
  drivers::MitDrive drive{params};  // the daemon's encoding path: clamping and NaN handling
  std::array<can::Frame, 1> out{};
  drive.encode_command(servoloop::JointCommand{position, velocity, kp, kd, torque}, out);
  return to_bytes(out[0].payload());
}

std::optional<py::dict> decode_reply(const std::string& model, const py::bytes& data) {
  const auto r = mit::decode_reply(limits_or_throw(model), from_bytes(data));
  if (!r) return std::nullopt;
  py::dict d;
  d["motor_id"] = r->motor_id;
  d["position"] = r->position_rad;
  d["velocity"] = r->velocity_rad_s;
  d["torque"] = r->torque_nm;
  d["has_status"] = r->has_status;
  d["temperature"] = r->has_status ? py::object(py::int_(r->temperature_c)) : py::object(py::none());
  d["error_code"] = r->has_status ? py::object(py::int_(r->error_code)) : py::object(py::none());
  d["error"] = r->has_status ? py::object(py::str(std::string(mit::error_code_name(r->error_code))))
                             : py::object(py::none());
  return d;
}

std::optional<py::dict> decode_command(const std::string& model, const py::bytes& data) {
  const auto c = mit::decode_command(limits_or_throw(model), from_bytes(data));
  if (!c) return std::nullopt;
  py::dict d;
  d["position"] = c->position_rad;
  d["velocity"] = c->velocity_rad_s;
  d["kp"] = c->kp_nm_per_rad;
  d["kd"] = c->kd_nm_s_per_rad;
  d["torque"] = c->torque_nm;
  return d;
}

py::bytes encode_reply(const std::string& model, std::uint8_t motor_id, double position, double velocity,
                       double torque, int temperature, std::uint8_t error_code, int length) {
  if (length != 6 && length != 8) throw ConfigError("reply length must be 6 or 8, not " + std::to_string(length));
  const mit::MitReply r{motor_id, position, velocity, torque, length == 8, temperature, error_code};
  std::array<std::uint8_t, mit::kLongReplyLength> out{};
  const auto format = length == 6 ? mit::MitReplyFormat::kShort6 : mit::MitReplyFormat::kLong8;
  const std::size_t n = mit::encode_reply(limits_or_throw(model), r, format, out);
  return to_bytes(std::span<const std::uint8_t>(out.data(), n));
}

}  // namespace

void bind_drivers(py::module_& m) {
  m.def("mit_model_limits", [](const std::string& model) { return limits_dict(limits_or_throw(model)); },
        py::arg("model"), "MIT scaling ranges of a model: dict p_min..t_max [rad, rad/s, N m/rad, N m s/rad, N m].");
  m.def("mit_known_models", [] {
        std::vector<std::string> names;
        for (const auto n : mit::known_models()) names.emplace_back(n);
        return names;
      },
        "Model names mit_model_limits accepts.");
  m.def("mit_encode_command", &encode_command, py::arg("model"), py::arg("node_id"), py::arg("position"),
        py::arg("velocity"), py::arg("kp"), py::arg("kd"), py::arg("torque"),
        "8-byte MIT command for node_id (sent on CAN id node_id), clamped into the model's ranges; "
        "NaN/inf anywhere gives a zero-torque command. [rad, rad/s, N m/rad, N m s/rad, N m]");
  m.def("mit_decode_command", &decode_command, py::arg("model"), py::arg("data"),
        "Decode an 8-byte command as the drive does: dict, or None for other lengths and special frames.");
  m.def("mit_decode_reply", &decode_reply, py::arg("model"), py::arg("data"),
        "Decode a 6- or 8-byte reply: dict (motor_id, position, velocity, torque, has_status, temperature, "
        "error_code, error), or None for other lengths.");
  m.def("mit_encode_reply", &encode_reply, py::arg("model"), py::arg("motor_id"), py::arg("position"),
        py::arg("velocity"), py::arg("torque"), py::arg("temperature") = 25, py::arg("error_code") = 0,
        py::arg("length") = 8, "A drive's reply (6 or 8 bytes), as the simulator sends it.");
  m.def("mit_enter_frame", [] { return special(mit::MitSpecial::kEnterMotorMode); },
        "FF FF FF FF FF FF FF FC: enter motor mode.");
  m.def("mit_exit_frame", [] { return special(mit::MitSpecial::kExitMotorMode); },
        "FF FF FF FF FF FF FF FD: exit motor mode.");
  m.def("mit_zero_frame", [] { return special(mit::MitSpecial::kSetZero); },
        "FF FF FF FF FF FF FF FE: make the present position zero.");
}

}  // namespace servoloop::bindings
