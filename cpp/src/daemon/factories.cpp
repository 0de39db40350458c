#include "factories.hpp"

#include "servoloop/can/socketcan_bus.hpp"
#include "servoloop/control/pid_controller.hpp"
#include "servoloop/core/error.hpp"
#include "servoloop/drivers/mit_codec.hpp"
#include "servoloop/drivers/mit_drive.hpp"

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
  }
  throw ConfigError("joints." + joint.name + ".protocol: unsupported");
}

namespace {

control::DerivativeMode derivative_mode(DerivativeSource s) {
  return s == DerivativeSource::kMeasured ? control::DerivativeMode::kMeasured : control::DerivativeMode::kFiltered;
}

control::AntiWindup anti_windup(AntiWindup a) {
  switch (a) {
    case AntiWindup::kNone: return control::AntiWindup::kNone;
    case AntiWindup::kClamp: return control::AntiWindup::kClamp;
    case AntiWindup::kBackCalculation: return control::AntiWindup::kBackCalculation;
  }
  return control::AntiWindup::kClamp;
}

}  // namespace

std::unique_ptr<control::Controller> make_controller(const JointConfig& joint, double rate_hz) {
  const PidConfig& c = joint.controller.pid;
  control::PidJointOptions o;
  o.kp = c.kp;
  o.ki = c.ki;
  o.kd = c.kd;
  o.tf = c.tf;
  o.derivative = derivative_mode(c.derivative);
  o.anti_windup = anti_windup(c.anti_windup);
  o.tt = c.tt;
  o.integral_limit = c.integral_limit;
  o.b = c.b;
  o.c = c.c;
  o.torque_limit_nm = joint.torque_limit_nm;
  control::PidControllerOptions options;
  options.dt_s = 1.0 / rate_hz;
  options.joints = {o};
  return std::make_unique<control::PidController>(options);
}

}  // namespace servoloop::daemon
