// PidController: gathers a joint group's spans into the Pid's vectors and writes torques back.
#include "servoloop/control/pid_controller.hpp"

#include <algorithm>
#include <cmath>
#include <string>

#include "servoloop/core/error.hpp"

namespace servoloop::control {

PidParams to_pid_params(const PidControllerOptions& options) {
  const auto n = static_cast<Eigen::Index>(options.joints.size());
  if (n == 0) throw ConfigError("PidControllerOptions.joints is empty: a group needs >= 1 joint");
  PidParams p = PidParams::parallel(n, options.dt_s, 0.0);
  p.derivative_window = static_cast<Eigen::Index>(options.joints.front().derivative_window);
  for (Eigen::Index i = 0; i < n; ++i) {
    const PidJointOptions& j = options.joints[static_cast<std::size_t>(i)];
    const std::string where = "joints[" + std::to_string(i) + "].";
    if (j.derivative_window != options.joints.front().derivative_window) {
      throw ConfigError(where + "derivative_window = " + std::to_string(j.derivative_window) +
                        ": expected the same window as joints[0] (" +
                        std::to_string(options.joints.front().derivative_window) + "), the Pid has one");
    }
    if (!(j.torque_limit_nm > 0.0)) {
      throw ConfigError(where + "torque_limit_nm = " + std::to_string(j.torque_limit_nm) +
                        ": expected > 0 N m (inf = unlimited)");
    }
    if (!(j.integral_limit >= 0.0)) {
      throw ConfigError(where + "integral_limit = " + std::to_string(j.integral_limit) +
                        ": expected >= 0 N m (inf = unbounded)");
    }
    p.kp[i] = j.kp;
    p.ki[i] = j.ki;
    p.kd[i] = j.kd;
    p.tf_s[i] = j.tf;
    p.derivative[static_cast<std::size_t>(i)] = j.derivative;
    p.anti_windup[static_cast<std::size_t>(i)] = j.anti_windup;
    p.tt_s[i] = j.tt;
    p.integral_min[i] = -j.integral_limit;
    p.integral_max[i] = j.integral_limit;
    p.b[i] = j.b;
    p.c[i] = j.c;
    p.output_min[i] = -j.torque_limit_nm;
    p.output_max[i] = j.torque_limit_nm;
    p.output_rate_limit[i] = j.torque_rate_limit_nm_s;
    p.deadband[i] = j.deadband_rad;
    p.wrap[i] = j.continuous;
  }
  try {
    p.validate();
  } catch (const ConfigError& e) {
    throw ConfigError(std::string("PID joint group: ") + e.what() + " (axis i is joints[i])");
  }
  return p;
}

PidController::PidController(const PidControllerOptions& options)
    : pid_(to_pid_params(options)),
      r_(Eigen::VectorXd::Zero(pid_.size())),
      y_(Eigen::VectorXd::Zero(pid_.size())),
      ff_(Eigen::VectorXd::Zero(pid_.size())),
      velocity_(Eigen::VectorXd::Zero(pid_.size())) {
  const auto& modes = pid_.params().derivative;
  uses_velocity_ = std::find(modes.begin(), modes.end(), DerivativeMode::kMeasured) != modes.end();
}

void PidController::update(std::span<const JointState> states,
                           std::span<const Setpoint> setpoints,
                           std::span<JointCommand> commands) noexcept {
  const std::size_t n = size();
  if (states.size() != n || setpoints.size() != n || commands.size() != n) {
    fault_ = true;
    write(commands);
    return;
  }
  for (std::size_t i = 0; i < n; ++i) {
    const auto k = static_cast<Eigen::Index>(i);
    r_[k] = setpoints[i].position_rad;
    y_[k] = states[i].position_rad;
    ff_[k] = setpoints[i].torque_ff_nm;
    velocity_[k] = states[i].velocity_rad_s;
  }
  if (uses_velocity_) {
    pid_.update(r_, y_, ff_, velocity_);
  } else {
    pid_.update(r_, y_, ff_);
  }
  write(commands);
}

void PidController::write(std::span<JointCommand> commands) const noexcept {
  const std::size_t n = std::min(commands.size(), size());
  for (std::size_t i = 0; i < n; ++i) {
    // Pure torque control: the drive's own impedance loop is off.
    commands[i] = JointCommand{};
    commands[i].torque_nm = pid_.output()[static_cast<Eigen::Index>(i)];
  }
}

void PidController::reset() noexcept {
  pid_.reset();
  fault_ = false;
}

}  // namespace servoloop::control
