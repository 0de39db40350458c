#pragma once
// The vocabulary every area shares about one joint: what a drive measured (JointState), what a
// controller wants it to do (Setpoint), what is sent to the drive (JointCommand), and how many
// joints and buses one loop carries. Kept in core so that the math areas (control, dynamics) do
// not depend on the drivers, nor the drivers on the controllers.
#include <array>
#include <cstddef>
#include <cstdint>
#include <string_view>

namespace servoloop {

/// Joints one control loop (its supervisor, setpoint table and telemetry record) carries.
inline constexpr std::size_t kMaxJoints = 16;
/// CAN buses one control loop drives.
inline constexpr std::size_t kMaxBuses = 8;

/// Measured state of one joint as the drive reports it (SI units, joint side).
struct JointState {
  double position_rad = 0.0;    ///< [rad]
  double velocity_rad_s = 0.0;  ///< [rad/s]
  double torque_nm = 0.0;       ///< [N m] measured/estimated by the drive
  double temperature_c = 0.0;   ///< [deg C], 0 when the protocol does not report it
  std::uint8_t error_code = 0;  ///< protocol-specific drive error code, 0 = none
  std::int64_t stamp_ns = 0;    ///< receive time of the frame that produced this state [ns]
};

/// One command to a drive. Torque control is kp = kd = 0 with torque_nm set; drives that run an
/// impedance loop themselves (MIT mode) also honour the position/velocity/gain fields.
struct JointCommand {
  double position_rad = 0.0;    ///< [rad]
  double velocity_rad_s = 0.0;  ///< [rad/s]
  double kp_nm_per_rad = 0.0;   ///< drive-side stiffness [N m/rad]
  double kd_nm_s_per_rad = 0.0; ///< drive-side damping [N m s/rad]
  double torque_nm = 0.0;       ///< feedforward / torque command [N m]
};

/// What a drive's own control loop follows, chosen by the joint's controller: torque from the host
/// (every controller but drive_position / drive_velocity), or a position or velocity target that the
/// drive's cascade closes at its own rate, with the host's feedforward (docs/control-modes.md).
enum class CommandMode : std::uint8_t {
  kTorque,    ///< ODrive TORQUE_CONTROL, CiA 402 cyclic synchronous torque; MIT kp = kd = 0
  kPosition,  ///< ODrive POSITION_CONTROL, CiA 402 cyclic synchronous position; MIT p_des with kp, kd
  kVelocity,  ///< ODrive VELOCITY_CONTROL, CiA 402 cyclic synchronous velocity; MIT v_des with kd
};
/// Spelling of each CommandMode in status and docs, indexed by its value.
inline constexpr std::array<std::string_view, 3> kCommandModeNames{"torque", "position", "velocity"};

/// Desired motion of one joint at the current instant.
struct Setpoint {
  double position_rad = 0.0;         ///< [rad]
  double velocity_rad_s = 0.0;       ///< [rad/s]
  double acceleration_rad_s2 = 0.0;  ///< [rad/s^2]
  double torque_ff_nm = 0.0;         ///< feedforward torque [N m]
};

}  // namespace servoloop
