#include "factories.hpp"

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

std::unique_ptr<drivers::Drive> make_drive(const JointConfig& joint) {
  if (joint.protocol == nullptr) throw ConfigError("joints." + joint.name + ".protocol: none given");
  try {
    return joint.protocol->make_drive({joint.node_id, joint.model, joint.drive});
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

std::optional<control::MotionLimits> setpoint_limits(const JointConfig& joint) { return joint.trajectory; }

}  // namespace servoloop::daemon
