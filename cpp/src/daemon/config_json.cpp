// Config -> JSON: the normalized document, keys mirroring the TOML schema, every default filled.
#include <array>
#include <nlohmann/json.hpp>

#include "servoloop/daemon/config.hpp"

namespace servoloop::daemon {
namespace {

using Json = nlohmann::ordered_json;  // schema order, and joints in index order

std::string octal_mode(std::uint32_t mode) {
  constexpr int kDigits = 4;
  std::array<char, kDigits> digits{};
  for (int i = kDigits - 1; i >= 0; --i, mode >>= 3) digits[static_cast<std::size_t>(i)] = static_cast<char>('0' + (mode & 07));
  return std::string(digits.begin(), digits.end());
}

Json matrix_json(const Eigen::MatrixXd& m) {
  Json rows = Json::array();
  for (Eigen::Index i = 0; i < m.rows(); ++i) {
    Json row = Json::array();
    for (Eigen::Index j = 0; j < m.cols(); ++j) row.push_back(m(i, j));
    rows.push_back(std::move(row));
  }
  return rows;
}

Json state_feedback_json(const ControllerConfig& c) {
  const StateFeedbackConfig& f = c.state_feedback;
  Json out = {{"type", to_string(c.type)}, {"gain", matrix_json(f.gain)}};
  if (c.type == ControllerType::kStateFeedback) return out;
  out["a"] = matrix_json(f.a);
  out["b"] = matrix_json(f.b);
  if (c.type == ControllerType::kLqr) {
    out["q"] = matrix_json(f.q);
    out["r"] = matrix_json(f.r);
  } else {
    Json poles = Json::array();
    for (const auto& z : f.poles) poles.push_back(z.imag() == 0.0 ? Json(z.real()) : Json{z.real(), z.imag()});
    out["poles"] = std::move(poles);
  }
  return out;
}

Json pid_json(const ControllerConfig& c) {
  const PidConfig& p = c.pid;
  return {{"type", to_string(c.type)},
          {"kp", p.kp},
          {"ki", p.ki},
          {"kd", p.kd},
          {"tf", p.tf},
          {"derivative", to_string(p.derivative)},
          {"anti_windup", to_string(p.anti_windup)},
          {"tt", p.tt},
          {"integral_limit", p.integral_limit},  // inf is written as null: JSON has no infinity
          {"b", p.b},
          {"c", p.c},
          {"derivative_window", p.derivative_window},
          {"torque_rate_limit", p.torque_rate_limit},  // inf is written as null, like integral_limit
          {"deadband", p.deadband},
          {"continuous", p.continuous}};
}

Json trajectory_json(const std::optional<TrajectoryConfig>& t) {
  if (!t) return nullptr;
  return {{"max_velocity", t->max_velocity},
          {"max_acceleration", t->max_acceleration},
          {"max_jerk", t->max_jerk}};
}

Json dynamics_json(const ControllerConfig& c) {
  const DynamicsControllerConfig& d = c.dynamics;
  return {{"type", to_string(c.type)}, {"urdf", d.urdf.string()}, {"kp", d.kp}, {"kd", d.kd}, {"urdf_joints", d.urdf_joints}, {"gravity", d.gravity}};
}

Json controller_json(const ControllerConfig& c) {
  switch (c.type) {
    case ControllerType::kPid: return pid_json(c);
    case ControllerType::kComputedTorque:
    case ControllerType::kGravityPd: return dynamics_json(c);
    default: return state_feedback_json(c);
  }
}

Json observer_json(const std::optional<ObserverConfig>& o) {
  if (!o) return nullptr;
  return {{"type", to_string(o->type)},
          {"alpha", o->alpha},
          {"beta", o->beta},
          {"accel_std", o->accel_std},
          {"resolution", o->resolution}};
}

Json joint_json(const JointConfig& j) {
  return {{"bus", j.bus},
          {"protocol", to_string(j.protocol)},
          {"node_id", j.node_id},
          {"model", j.model},
          {"drive",
           {{"gear_ratio", j.drive.gear_ratio},
            {"increments_per_rev", j.drive.increments_per_rev},
            {"rated_torque", j.drive.rated_torque},
            {"heartbeat_ms", j.drive.heartbeat_ms}}},
          {"position_limits", {j.position_min_rad, j.position_max_rad}},
          {"velocity_limit", j.velocity_limit_rad_s},
          {"torque_limit", j.torque_limit_nm},
          {"initial_setpoint", j.initial_setpoint_rad ? Json(*j.initial_setpoint_rad) : Json("hold")},
          {"controller", j.group.empty() ? controller_json(j.controller) : Json(nullptr)},
          {"trajectory", trajectory_json(j.trajectory)},
          {"observer", observer_json(j.observer)},
          {"group", j.group.empty() ? Json(nullptr) : Json(j.group)}};
}

Json config_json(const Config& c) {
  Json buses = Json::object();
  for (const BusConfig& b : c.buses) buses[b.name] = {{"interface", b.interface}, {"fd", b.fd}, {"sync", b.sync}};
  Json joints = Json::object();
  for (const JointConfig& j : c.joints) joints[j.name] = joint_json(j);
  Json groups = Json::object();
  for (const GroupConfig& g : c.groups) groups[g.name] = {{"joints", g.joints}, {"controller", controller_json(g.controller)}};
  return {{"loop",
           {{"rate_hz", c.loop.rate_hz},
            {"priority", c.loop.priority},
            {"cpu", c.loop.cpu},
            {"lock_memory", c.loop.lock_memory},
            {"watchdog_cycles", c.loop.watchdog_cycles},
            {"overrun_limit", c.loop.overrun_limit},
            {"tx_blocked_cycles", c.loop.tx_blocked_cycles}}},
          {"socket", {{"path", c.socket.path.string()}, {"mode", octal_mode(c.socket.mode)}}},
          {"telemetry",
           {{"csv", c.telemetry.csv.empty() ? Json(nullptr) : Json(c.telemetry.csv.string())},
            {"ring_capacity", c.telemetry.ring_capacity},
            {"decimation", c.telemetry.decimation}}},
          {"buses", buses},
          {"joints", joints},
          {"groups", groups}};
}

}  // namespace

std::string to_json(const Config& config, int indent) {
  // Paths may hold bytes that are not UTF-8; replace them rather than throw.
  return config_json(config).dump(indent, ' ', false, Json::error_handler_t::replace);
}

}  // namespace servoloop::daemon
