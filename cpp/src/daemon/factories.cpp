#include "factories.hpp"

#include "servoloop/can/socketcan_bus.hpp"
#include "servoloop/control/pid_controller.hpp"
#include "servoloop/control/state_feedback_controller.hpp"
#include "servoloop/dynamics/joint_controllers.hpp"
#include "servoloop/dynamics/model.hpp"
#include "servoloop/core/error.hpp"
#include "servoloop/drivers/cia402_drive.hpp"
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
    case Protocol::kCia402: {
      drivers::Cia402DriveParams p;
      p.node_id = static_cast<std::uint8_t>(joint.node_id);
      p.mode = drivers::cia402::Mode::kCyclicSyncTorque;  // the daemon's controllers compute the torque
      p.scaling.increments_per_rev = joint.drive.increments_per_rev;
      p.scaling.gear_ratio = joint.drive.gear_ratio;
      p.scaling.rated_torque_nm = joint.drive.rated_torque;
      p.heartbeat_ms = static_cast<std::uint16_t>(joint.drive.heartbeat_ms);
      return std::make_unique<drivers::Cia402Drive>(p);
    }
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

Eigen::VectorXd as_vector(const std::vector<double>& v) {
  return Eigen::Map<const Eigen::VectorXd>(v.data(), static_cast<Eigen::Index>(v.size()));
}

std::unique_ptr<control::Controller> make_model_based(const ControllerConfig& c, const std::vector<double>& limits) {
  dynamics::Model model = dynamics::Model::from_urdf_file(c.dynamics.urdf.string());
  model.set_gravity(dynamics::Vector3(c.dynamics.gravity[0], c.dynamics.gravity[1], c.dynamics.gravity[2]));
  const Eigen::VectorXd kp = as_vector(c.dynamics.kp), kd = as_vector(c.dynamics.kd), lim = as_vector(limits);
  if (c.type == ControllerType::kComputedTorque) {
    return std::make_unique<dynamics::ComputedTorqueController>(std::move(model), kp, kd, lim);
  }
  return std::make_unique<dynamics::GravityPdController>(std::move(model), kp, kd, lim);
}

/// Any non-pid controller of joints whose torque limits are `limits`, in their order.
std::unique_ptr<control::Controller> make_multi_joint(const ControllerConfig& c, const std::vector<double>& limits) {
  if (c.type == ControllerType::kComputedTorque || c.type == ControllerType::kGravityPd) {
    return make_model_based(c, limits);
  }
  return make_state_feedback(c.state_feedback, limits);
}

}  // namespace

std::unique_ptr<control::Controller> make_controller(const JointConfig& joint, double rate_hz) {
  if (joint.controller.type == ControllerType::kPid) return make_pid(joint, rate_hz);
  return make_multi_joint(joint.controller, {joint.torque_limit_nm});
}

std::unique_ptr<control::Controller> make_group_controller(const GroupConfig& group, const Config& config) {
  std::vector<double> limits;
  for (const std::size_t i : group.indices) limits.push_back(config.joints[i].torque_limit_nm);
  if (group.controller.type == ControllerType::kPid) {
    throw ConfigError("groups." + group.name + ".controller: a group cannot run a pid controller");
  }
  return make_multi_joint(group.controller, limits);
}

std::optional<control::MotionLimits> setpoint_limits(const JointConfig& joint) {
  if (!joint.trajectory) return std::nullopt;
  const TrajectoryConfig& t = *joint.trajectory;
  return control::MotionLimits{t.max_velocity, t.max_acceleration, t.max_jerk};
}

}  // namespace servoloop::daemon
