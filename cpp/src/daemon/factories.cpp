#include "factories.hpp"

#include "servoloop/can/socketcan_bus.hpp"
#include "servoloop/control/pid_controller.hpp"
#include "servoloop/control/state_feedback_controller.hpp"
#include "servoloop/core/error.hpp"
#include "servoloop/drivers/mit_codec.hpp"
#include "servoloop/drivers/mit_drive.hpp"
#include "servoloop/drivers/odrive_drive.hpp"

namespace servoloop::daemon {

std::unique_ptr<can::Bus> make_bus(const BusConfig& bus) {
  can::SocketCanOptions options;
  options.fd = bus.fd;
  return std::make_unique<can::SocketCanBus>(bus.interface, options);
}

std::unique_ptr<drivers::Drive> make_drive(const JointConfig& joint) {
  switch (joint.protocol) {
    case Protocol::kMit: {
      const auto limits = drivers::mit::model_limits(joint.model);
      if (!limits) throw ConfigError("joints." + joint.name + ".model: unknown MIT-mode model '" + joint.model + "'");
      drivers::MitDriveParams p;
      p.node_id = joint.node_id;
      p.limits = *limits;
      return std::make_unique<drivers::MitDrive>(p);
    }
    case Protocol::kOdrive: {
      drivers::OdriveDriveParams p;
      p.node_id = joint.node_id;
      p.gear_ratio = joint.drive.gear_ratio;
      p.mode = drivers::OdriveCommandMode::kTorque;  // the daemon's controllers compute the torque
      return std::make_unique<drivers::OdriveDrive>(p);
    }
    case Protocol::kCia402:
      break;
  }
  throw ConfigError("joints." + joint.name + ".protocol: unsupported");
}

namespace {

std::unique_ptr<control::Controller> make_pid(const JointConfig& joint, double rate_hz) {
  const PidConfig& c = joint.controller.pid;
  control::PidJointOptions o;
  o.kp = c.kp;
  o.ki = c.ki;
  o.kd = c.kd;
  o.tf = c.tf;
  o.derivative = c.derivative;
  o.anti_windup = c.anti_windup;
  o.tt = c.tt;
  o.integral_limit = c.integral_limit;
  o.b = c.b;
  o.c = c.c;
  o.torque_limit_nm = joint.torque_limit_nm;
  o.torque_rate_limit_nm_s = c.torque_rate_limit;
  o.deadband_rad = c.deadband;
  o.continuous = c.continuous;
  control::PidControllerOptions options;
  options.dt_s = 1.0 / rate_hz;
  options.joints = {o};
  options.derivative_window = static_cast<Eigen::Index>(c.derivative_window);
  return std::make_unique<control::PidController>(options);
}

std::unique_ptr<control::Controller> make_state_feedback(const StateFeedbackConfig& c,
                                                         std::vector<double> torque_limits_nm) {
  return std::make_unique<control::StateFeedbackController>(c.gain, std::move(torque_limits_nm));
}

}  // namespace

std::unique_ptr<control::Controller> make_controller(const JointConfig& joint, double rate_hz) {
  if (joint.controller.type == ControllerType::kPid) return make_pid(joint, rate_hz);
  return make_state_feedback(joint.controller.state_feedback, {joint.torque_limit_nm});
}

std::unique_ptr<control::Controller> make_group_controller(const GroupConfig& group, const Config& config) {
  std::vector<double> limits;
  for (const std::size_t i : group.indices) limits.push_back(config.joints[i].torque_limit_nm);
  if (group.controller.type == ControllerType::kPid) {
    throw ConfigError("groups." + group.name + ".controller: a group cannot run a pid controller");
  }
  return make_state_feedback(group.controller.state_feedback, std::move(limits));
}

std::optional<control::MotionLimits> setpoint_limits(const JointConfig& joint) {
  if (!joint.trajectory) return std::nullopt;
  const TrajectoryConfig& t = *joint.trajectory;
  return control::MotionLimits{t.max_velocity, t.max_acceleration, t.max_jerk};
}

}  // namespace servoloop::daemon
