#include "factories.hpp"

#include <algorithm>
#include <cmath>

#include "daemon/controllers.hpp"
#include "servoloop/can/socketcan_bus.hpp"
#include "servoloop/core/error.hpp"
#include "servoloop/drivers/protocols.hpp"

namespace servoloop::daemon {

std::unique_ptr<can::Bus> make_bus(const BusConfig& bus) {
  can::SocketCanOptions options;
  options.fd = bus.fd;
  return std::make_unique<can::SocketCanBus>(bus.interface, options);
}

std::unique_ptr<drivers::Drive> make_drive(const JointConfig& joint, std::uint8_t master_node_id) {
  if (joint.protocol == nullptr) throw ConfigError("joints." + joint.name + ".protocol: none given");
  try {
    return joint.protocol->make_drive({joint.node_id, joint.model, joint.drive, master_node_id, joint.drive_control});
  } catch (const ConfigError& e) {
    throw ConfigError("joints." + joint.name + "." + e.what());
  }
}

std::unique_ptr<control::Controller> make_controller(const JointConfig& joint, double rate_hz) {
  return detail::controller_kind(joint.controller.type).make(joint.controller, {rate_hz, {joint.torque_limit_nm}});
}

std::unique_ptr<control::Controller> make_group_controller(const GroupConfig& group, const Config& config) {
  const detail::ControllerKind& kind = detail::controller_kind(group.controller.type);
  if (!kind.group_allowed) {
    throw ConfigError("groups." + group.name + ".controller: a group cannot run a " + std::string(kind.name) +
                      " controller");
  }
  detail::ControllerJoints joints{config.loop.rate_hz, {}};
  for (const std::size_t i : group.indices) joints.torque_limits.push_back(config.joints[i].torque_limit_nm);
  return kind.make(group.controller, joints);
}

std::uint32_t cycles_of_ms(std::uint32_t ms, double rate_hz) {
  const double cycles = std::ceil(static_cast<double>(ms) * rate_hz / 1000.0 - 1e-9);
  return static_cast<std::uint32_t>(std::max(1.0, cycles));
}

rt::JointLimits joint_limits(const JointConfig& joint, double rate_hz) {
  const FaultConfig& f = joint.fault;
  rt::JointLimits l;
  l.position_min_rad = joint.position_min_rad;
  l.position_max_rad = joint.position_max_rad;
  l.velocity_limit_rad_s = joint.velocity_limit_rad_s;
  l.brake_decel_rad_s2 = f.brake_decel_rad_s2;
  l.following_error_rad = f.following_error_rad;
  l.following_error_cycles = cycles_of_ms(f.following_error_ms, rate_hz);
  l.temperature_limit_c = f.temperature_limit_c;
  return l;
}

rt::JointReaction joint_reaction(const JointConfig& joint, double rate_hz) {
  const FaultConfig& f = joint.fault;
  rt::JointReaction r;
  r.kind = f.reaction;
  // Full torque at a tenth of the velocity limit: strong braking that still ends smoothly at rest.
  r.damping_nm_s_per_rad = f.damping_nm_s_per_rad > 0.0 ? f.damping_nm_s_per_rad
                                                         : 10.0 * joint.torque_limit_nm / joint.velocity_limit_rad_s;
  r.hold_kp_nm_per_rad = f.hold_kp_nm_per_rad;
  r.hold_kd_nm_s_per_rad = f.hold_kd_nm_s_per_rad;
  r.disable_cycles = f.disable_ms == 0 ? 1 : cycles_of_ms(f.disable_ms, rate_hz);
  r.rest_velocity_rad_s = f.rest_velocity_rad_s;
  r.rest_cycles = cycles_of_ms(10, rate_hz);
  return r;
}

std::optional<control::MotionLimits> setpoint_limits(const JointConfig& joint) { return joint.trajectory; }

}  // namespace servoloop::daemon
