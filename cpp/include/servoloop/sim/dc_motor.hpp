#pragma once
// DcMotor: a geared DC motor + load as one rigid inertia with viscous and Coulomb friction,
// joint side. J dv/dt = tau - b v - c sgn(v), integrated with semi-implicit Euler at the step the
// caller chooses (the simulator uses a fixed sub-step). The Coulomb term sticks at zero velocity
// while the applied torque cannot break it free, so it does not chatter through zero.
// See docs/simulator.md for the equations.
#include <limits>

namespace servoloop::sim {

/// Physical parameters (SI units). Friction, torque limit and load are on the joint side.
struct DcMotorParams {
  double rotor_inertia = 1e-3;  ///< [kg m^2] at the motor shaft (reflected as gear_ratio^2)
  double gear_ratio = 1.0;      ///< motor turns per joint turn (> 0)
  double load_inertia = 0.0;    ///< [kg m^2] rigidly attached at the joint
  double viscous = 0.0;         ///< b [N m s/rad]
  double coulomb = 0.0;         ///< c [N m], also the breakaway (stiction) torque
  double torque_limit = std::numeric_limits<double>::infinity();  ///< |tau| saturation [N m]

  /// Total inertia seen at the joint: rotor_inertia * gear_ratio^2 + load_inertia [kg m^2].
  double joint_inertia() const noexcept { return rotor_inertia * gear_ratio * gear_ratio + load_inertia; }
};

/// Throws ConfigError naming the first bad field (inertia <= 0, negative friction, ...).
void validate(const DcMotorParams& params);

/// Joint state of the plant.
struct DcMotorState {
  double position_rad = 0.0;     ///< [rad]
  double velocity_rad_s = 0.0;   ///< [rad/s]
  double torque_nm = 0.0;        ///< torque applied in the last step, after saturation [N m]
  double friction_nm = 0.0;      ///< Coulomb (or stiction) torque acting in the last step [N m]
  bool stuck = true;             ///< held by stiction in the last step
};

class DcMotor {
 public:
  /// Throws ConfigError for invalid params.
  explicit DcMotor(const DcMotorParams& params, double position_rad = 0.0, double velocity_rad_s = 0.0);

  /// Advance by dt_s [s] with torque_cmd_nm [N m] (saturated at torque_limit; NaN as 0).
  void step(double torque_cmd_nm, double dt_s) noexcept;

  /// Place the plant at a state (no torque, not stuck unless velocity is 0).
  void reset(double position_rad, double velocity_rad_s = 0.0) noexcept;

  const DcMotorParams& params() const noexcept { return params_; }
  const DcMotorState& state() const noexcept { return state_; }

 private:
  DcMotorParams params_;
  double inertia_;  // joint_inertia(), cached
  DcMotorState state_{};
};

}  // namespace servoloop::sim
