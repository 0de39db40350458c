#pragma once
// PidController: a Pid over a joint group behind the Controller interface the control loop runs.
// Per joint r = setpoint position, y = measured position, feedforward = setpoint torque, and (for
// "measured" joints) the drive's velocity as the D input; the result is a pure torque command
// (drive-side kp = kd = 0). Options mirror the daemon's per-joint [controller] table.
#include <cstdint>
#include <limits>
#include <span>
#include <vector>

#include "servoloop/control/controller.hpp"
#include "servoloop/control/pid.hpp"

namespace servoloop::control {

/// PID options of one joint (the daemon's `joints.<name>.controller` keys plus its torque limit).
struct PidJointOptions {
  double kp = 0.0;  ///< proportional gain [N m/rad]
  double ki = 0.0;  ///< integral gain [N m/(rad s)]
  double kd = 0.0;  ///< derivative gain [N m s/rad]
  double tf = 0.0;  ///< derivative filter time constant [s]; 0 = plain backward difference
  DerivativeMode derivative = DerivativeMode::kMeasured;  ///< "measured" uses the drive velocity
  AntiWindup anti_windup = AntiWindup::kClamp;            ///< integrator protection
  double tt = 0.0;  ///< back-calculation tracking time [s]; 0 = automatic
  double integral_limit = std::numeric_limits<double>::infinity();  ///< bound on |I| [N m]
  double b = 1.0;   ///< setpoint weight of the P term
  double c = 0.0;   ///< setpoint weight of the D term
  double torque_limit_nm = std::numeric_limits<double>::infinity();  ///< |torque| limit [N m]
  double torque_rate_limit_nm_s = std::numeric_limits<double>::infinity();  ///< [N m/s]
  double deadband_rad = 0.0;  ///< dead zone on the position error [rad]
  bool continuous = false;    ///< continuous joint: position errors wrapped to [-pi, pi]
};

/// A joint group: period and one PidJointOptions per joint (in the group's joint order).
struct PidControllerOptions {
  double dt_s = 0.0;                    ///< control period [s]
  std::vector<PidJointOptions> joints;  ///< one entry per joint
  Eigen::Index derivative_window = 3;   ///< samples for "moving_average" joints
};

/// The PidParams a PidControllerOptions stands for (ConfigError names joints[i].field).
PidParams to_pid_params(const PidControllerOptions& options);

class PidController final : public Controller {
 public:
  /// Throws ConfigError for invalid options (message names joints[i] and the field).
  explicit PidController(const PidControllerOptions& options);

  std::size_t size() const noexcept override { return static_cast<std::size_t>(pid_.size()); }

  /// Spans shorter or longer than size(): the commands are held at the last torques, nothing
  /// is computed, and fault() latches until reset().
  void update(std::span<const JointState> states, std::span<const Setpoint> setpoints,
              std::span<JointCommand> commands) noexcept override;

  void reset() noexcept override;

  /// The Pid's fault (non-finite state or setpoint) or a span size mismatch, until reset().
  bool fault() const noexcept { return fault_ || pid_.fault(); }

  /// The underlying Pid (gains at run time, manual mode, terms for telemetry).
  Pid& pid() noexcept { return pid_; }
  /// The underlying Pid.
  const Pid& pid() const noexcept { return pid_; }

 private:
  void write(std::span<JointCommand> commands) const noexcept;

  Pid pid_;
  bool uses_velocity_ = false;
  bool fault_ = false;
  Eigen::VectorXd r_, y_, ff_, velocity_;
};

}  // namespace servoloop::control
