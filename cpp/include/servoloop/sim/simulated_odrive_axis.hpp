#pragma once
// SimulatedOdriveAxis: one ODrive axis (CANSimple, firmware 0.6) around a DcMotor plant. It keeps
// the axis state machine (IDLE <-> CLOSED_LOOP_CONTROL, disarm on errors), runs the ODrive
// controller as the firmware's controller.cpp does (torque; velocity PI; position P -> velocity
// PI; the velocity limit, the overspeed error and the current limit) at every sub-step, sends its
// cyclic heartbeat and encoder estimates from step(), answers remote (RTR) Get_ requests and
// Get_Version, reads and writes the watchdog endpoints over RxSdo (TxSdo replies), and, once its
// watchdog is enabled (by the start-up configuration or over CAN), disarms with
// WATCHDOG_TIMER_EXPIRED when no frame reaches it for longer than the watchdog timeout. Units on
// the wire are the motor's: turns = joint rad * gear_ratio / 2 pi, N m at the motor = joint N m / gear_ratio.
// handle() and step() are noexcept and allocation-free. See docs/protocols/odrive.md.
#include <cstdint>
#include <span>
#include <string>
#include <string_view>

#include "servoloop/can/frame.hpp"
#include "servoloop/drivers/odrive_codec.hpp"
#include "servoloop/sim/dc_motor.hpp"
#include "servoloop/sim/simulated_drive.hpp"

namespace servoloop::sim {

/// Drive-side configuration; defaults are the firmware's where it has one.
struct SimulatedOdriveParams {
  std::uint32_t node_id = 0;                       ///< CANSimple node id (0..62)
  std::int64_t heartbeat_period_ns = 100'000'000;  ///< cyclic Heartbeat [ns] (heartbeat_msg_rate_ms 100); 0 = off
  std::int64_t encoder_period_ns = 10'000'000;     ///< cyclic Get_Encoder_Estimates [ns] (encoder_msg_rate_ms 10); 0 = off
  std::int64_t torques_period_ns = 0;              ///< cyclic Get_Torques [ns]; 0 = off (firmware default)
  /// Watchdog as if already configured in the firmware: > 0 = enable_watchdog true with this
  /// watchdog_timeout [ns]; 0 = the firmware default, enable_watchdog false (timeout 0).
  std::int64_t watchdog_timeout_ns = 0;
  drivers::odrive::FirmwareVersion firmware{0, 6, 10};  ///< reported by Get_Version
  drivers::odrive::HardwareVersion hardware{6, 2, 0};   ///< reported by Get_Version
  /// Ids the axis serves over RxSdo (its firmware build's flat_endpoints.json).
  drivers::odrive::EndpointIds endpoints{};
  // Controller and motor defaults: ODrive firmware fw-v0.5.6, Firmware/MotorControl/controller.hpp
  // (Controller::Config_t) and motor.hpp (Motor::Config_t); the 0.6 firmware keeps these values.
  float pos_gain = 20.0F;                          ///< [(turn/s)/turn] (controller.hpp pos_gain)
  float vel_gain = 1.0F / 6.0F;                    ///< [N m/(turn/s)] (controller.hpp vel_gain)
  float vel_integrator_gain = 2.0F / 6.0F;         ///< [N m/turn] (controller.hpp vel_integrator_gain)
  float vel_limit_turns_s = 2.0F;                  ///< [turn/s] setpoint clamp and torque-mode limit (controller.hpp vel_limit)
  /// Overspeed: |velocity| > vel_limit_tolerance * vel_limit disarms with VELOCITY_LIMIT_VIOLATION
  /// (controller.hpp vel_limit_tolerance, enable_overspeed_error true); infinity disables it.
  float vel_limit_tolerance = 1.2F;
  float current_limit_a = 10.0F;                   ///< [A] (motor.hpp current_lim)
  float torque_constant_nm_per_a = 0.04F;          ///< [N m/A] motor torque per q-axis current (motor.hpp torque_constant)
  float bus_voltage_v = 24.0F;                     ///< reported DC bus voltage [V]
  float fet_temperature_c = 25.0F;                 ///< reported power-stage temperature [deg C]
};

/// Rate of the firmware's control loop [Hz] (ODrive v3 board.h CURRENT_MEAS_HZ: 168 MHz /
/// (2 * 3500 * 3)); the velocity integrator's decay while saturated is 0.99 per loop at this rate.
inline constexpr double kOdriveControlLoopHz = 8000.0;

/// Throws ConfigError naming the bad field and the accepted range.
void validate(const SimulatedOdriveParams& params);

/// What the axis has seen and done.
struct SimulatedOdriveCounters {
  std::uint64_t rx_frames = 0;       ///< frames on our node id
  std::uint64_t tx_frames = 0;       ///< frames produced (replies and cyclic)
  std::uint64_t malformed = 0;       ///< frames on our node that did not decode (length, cmd id, RTR on a Set_)
  std::uint64_t unsupported = 0;     ///< valid frames we do not simulate (SDO, calibration states, voltage mode, ...)
  std::uint64_t inputs = 0;          ///< Set_Input_Pos/Vel/Torque accepted
  std::uint64_t state_requests = 0;  ///< Set_Axis_State frames
  std::uint64_t refused_arms = 0;    ///< CLOSED_LOOP_CONTROL requests refused because errors were active
  std::uint64_t requests = 0;        ///< Get_ requests answered
  std::uint64_t watchdog_trips = 0;  ///< disarms by the watchdog
  std::uint64_t estops = 0;          ///< Estop frames
  std::uint64_t clears = 0;          ///< Clear_Errors frames
  std::uint64_t reboots = 0;         ///< Reboot frames (action 0)
  std::uint64_t sdo_reads = 0;       ///< RxSdo reads answered
  std::uint64_t sdo_writes = 0;      ///< RxSdo writes applied
  std::uint64_t sdo_unknown = 0;     ///< RxSdo on an endpoint id the axis does not serve (no reply)
};

class SimulatedOdriveAxis final : public SimulatedDrive {
 public:
  /// The plant starts at rest at position_rad (joint side); the axis starts IDLE without errors.
  SimulatedOdriveAxis(const SimulatedOdriveParams& params, const DcMotorParams& motor, double position_rad = 0.0);

  std::string_view protocol() const noexcept override { return drivers::odrive::kProtocolName; }
  std::uint32_t node_id() const noexcept override { return params_.node_id; }
  /// Act on a frame on our node; remote Get_ requests are answered into out (at most one frame).
  SimHandleResult handle(const can::Frame& frame, std::int64_t now_ns, std::span<can::Frame> out) noexcept override;
  /// Watchdog, controller and plant for dt_s [s]; then the cyclic messages due at now_ns [ns].
  std::size_t step(double dt_s, std::int64_t now_ns, std::span<can::Frame> out) noexcept override;
  std::string counters_json() const override;

  bool enabled() const noexcept override { return state_ == drivers::odrive::AxisState::kClosedLoopControl; }
  /// True while WATCHDOG_TIMER_EXPIRED is among the active errors.
  bool timed_out() const noexcept override;
  double position_rad() const noexcept override;
  double velocity_rad_s() const noexcept override { return plant_.state().velocity_rad_s; }
  double torque_nm() const noexcept override { return plant_.state().torque_nm; }

  /// Position estimate [turn] (motor side, after Set_Absolute_Position).
  double position_turns() const noexcept;
  /// Velocity estimate [turn/s] (motor side).
  double velocity_turns_s() const noexcept;
  drivers::odrive::AxisState axis_state() const noexcept { return state_; }
  std::uint32_t active_errors() const noexcept { return active_errors_; }
  std::uint32_t disarm_reason() const noexcept { return disarm_reason_; }
  drivers::odrive::ControlMode control_mode() const noexcept { return control_mode_; }
  /// The velocity integrator's torque [N m] (the firmware's controller.vel_integrator_torque).
  double vel_integrator_torque_nm() const noexcept { return integrator_nm_; }
  /// Motor torque the controller asked for in the last sub-step [N m].
  double torque_setpoint_nm() const noexcept { return torque_setpoint_nm_; }
  /// Gains, limits and periods in force (changed by Set_Pos_Gain, Set_Vel_Gains, Set_Limits).
  const SimulatedOdriveParams& live_params() const noexcept { return live_; }
  const SimulatedOdriveParams& params() const noexcept { return params_; }
  const DcMotor& plant() const noexcept { return plant_; }
  DcMotor& plant() noexcept { return plant_; }
  const SimulatedOdriveCounters& counters() const noexcept { return counters_; }

  /// axis0.config.enable_watchdog as it stands (start-up configuration or written over CAN).
  bool watchdog_enabled() const noexcept { return enable_watchdog_; }
  /// axis0.config.watchdog_timeout as it stands [s].
  float watchdog_timeout_s() const noexcept { return watchdog_timeout_s_; }

  /// The message this axis would send now for a Get_ command (Heartbeat, estimates, ...), if any.
  bool make_message(drivers::odrive::Cmd cmd, can::Frame& out) const noexcept;

 private:
  void act_on(const drivers::odrive::Message& message) noexcept;
  // An RxSdo: apply it; the TxSdo reply, when the firmware sends one, goes to out.
  bool serve_sdo(const drivers::odrive::RxSdo& m, can::Frame& out) noexcept;
  void load_watchdog_config() noexcept;
  void request_state(std::uint32_t requested) noexcept;
  void disarm(std::uint32_t error_bit) noexcept;
  void reboot() noexcept;
  void reset_controller() noexcept;
  double controller_torque(double dt_s) noexcept;
  std::size_t emit_cyclic(std::int64_t now_ns, std::span<can::Frame> out) noexcept;

  SimulatedOdriveParams params_;
  SimulatedOdriveParams live_;  // params_ as changed over CAN since the last reboot
  DcMotor plant_;
  double turns_per_rad_;
  double offset_turns_ = 0.0;
  drivers::odrive::AxisState state_ = drivers::odrive::AxisState::kIdle;
  drivers::odrive::ControlMode control_mode_ = drivers::odrive::ControlMode::kPosition;
  std::uint32_t input_mode_ = 1;
  std::uint32_t active_errors_ = 0;
  std::uint32_t disarm_reason_ = 0;
  std::uint8_t procedure_result_ = 0;
  double input_pos_turns_ = 0.0, input_vel_turns_s_ = 0.0, input_torque_nm_ = 0.0;
  double integrator_nm_ = 0.0;
  double torque_setpoint_nm_ = 0.0;
  double since_feed_s_ = 0.0;
  bool enable_watchdog_ = false;   // axis0.config.enable_watchdog
  float watchdog_timeout_s_ = 0;   // axis0.config.watchdog_timeout [s]
  std::int64_t next_heartbeat_ns_ = 0, next_encoder_ns_ = 0, next_torques_ns_ = 0;
  SimulatedOdriveCounters counters_{};
};

}  // namespace servoloop::sim
