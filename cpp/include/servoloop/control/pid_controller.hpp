#pragma once
// PidController: a Pid over a joint group behind the Controller interface the control loop runs.
// Per joint r = setpoint position, y = measured position, feedforward = setpoint torque, and (for
// "measured" joints) the drive's velocity as the D input; the result is a pure torque command
// (drive-side kp = kd = 0). PidJointOptions is the daemon's per-joint [controller] table.
#include <cstdint>
#include <limits>
#include <span>
#include <vector>

#include "servoloop/control/controller.hpp"
#include "servoloop/control/pid.hpp"
#include "servoloop/core/describe.hpp"

namespace servoloop::control {

/// PID options of one joint: the daemon's `joints.<name>.controller` table (type = "pid") and,
/// set from the joint, its torque limit.
struct PidJointOptions {
  double kp = 0.0;  ///< proportional gain [N m/rad]
  double ki = 0.0;  ///< integral gain [N m/(rad s)]
  double kd = 0.0;  ///< derivative gain [N m s/rad]
  double tf = 0.0;  ///< derivative filter time constant [s]; 0 = plain backward difference
  DerivativeMode derivative = DerivativeMode::kMeasured;  ///< "measured" uses the drive velocity
  std::uint32_t derivative_window = 3;                    ///< differences averaged by kMovingAverage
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

/// The configuration keys of a PidJointOptions (torque_limit_nm is the joint's own key).
template <class V, class P>
  requires described_as<P, PidJointOptions>
constexpr void describe(V&& v, P& p) {
  v(Param{"kp", number_at_least(0, "[N m/rad]"), "proportional gain", kRequired}, p.kp);
  v(Param{"ki", number_at_least(0, "[N m/(rad s)]"), "integral gain"}, p.ki);
  v(Param{"kd", number_at_least(0, "[N m s/rad]"), "derivative gain"}, p.kd);
  v(Param{"tf", number_at_least(0, "[s]"), "derivative filter time constant; 0 = unfiltered"}, p.tf);
  v(Param{"derivative", choice(kDerivativeModeNames),
          "\"measured\" = the drive's velocity (no differentiation); "
          "\"filtered\" = position differentiated through tf; "
          "\"moving_average\" = mean of the last derivative_window differences"},
    p.derivative);
  v(Param{"derivative_window", integer_in(1, 1000),
          "backward differences averaged by derivative = \"moving_average\""},
    p.derivative_window);
  v(Param{"anti_windup", choice(kAntiWindupNames), "integrator protection while saturated"}, p.anti_windup);
  v(Param{"tt", number_at_least(0, "[s]"), "tracking time of back_calculation; 0 = automatic"}, p.tt);
  v(Param{"integral_limit", number_above_or_inf(0, "[N m]"), "bound on |I|"}, p.integral_limit);
  v(Param{"b", finite_number(), "setpoint weight of the P term"}, p.b);
  v(Param{"c", finite_number(), "setpoint weight of the D term"}, p.c);
  v(Param{"torque_rate_limit", number_above_or_inf(0, "[N m/s]"),
          "bound on how fast the torque command may change"},
    p.torque_rate_limit_nm_s);
  v(Param{"deadband", number_at_least(0, "[rad]"), "position errors smaller than this count as zero"},
    p.deadband_rad);
  v(Param{"continuous", boolean(), "continuous joint: position errors wrapped to [-pi, pi] (angle wrap)"},
    p.continuous);
}

/// A joint group: period and one PidJointOptions per joint (in the group's joint order; their
/// derivative_window must agree, the Pid has one).
struct PidControllerOptions {
  double dt_s = 0.0;                    ///< control period [s]
  std::vector<PidJointOptions> joints;  ///< one entry per joint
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
