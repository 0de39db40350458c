#pragma once
// OdriveDrive: the host side of one ODrive axis (CANSimple, firmware 0.6) behind the Drive
// interface, in SI units on the joint side: positions [rad] = turns * 2 pi / gear_ratio, torques
// [N m] = motor torque * gear_ratio. Feedback freshness (feedback_count) advances on encoder
// estimates only; heartbeats carry the axis error into state().error_code.
//
// The ODrive's watchdog (axis0.config.enable_watchdog) disarms the axis when no frame reaches it
// for watchdog_timeout; set-up (odrive::set_up_watchdog, the protocol row's set_up) sets it to
// watchdog_timeout_ms over RxSdo and reads it back, so the loop must keep sending commands every
// cycle. Its cyclic encoder message must come at least once per control period
// (encoder_msg_rate_ms = period) or the supervisor sees stale feedback. See
// docs/protocols/odrive.md.
#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <string_view>

#include "servoloop/can/frame.hpp"
#include "servoloop/drivers/drive.hpp"
#include "servoloop/drivers/odrive_codec.hpp"

namespace servoloop::drivers {

/// Which CANSimple input the cycle's command is sent as.
enum class OdriveCommandMode : std::uint8_t {
  kTorque,    ///< TORQUE_CONTROL, Set_Input_Torque(torque_nm)
  kVelocity,  ///< VELOCITY_CONTROL, Set_Input_Vel(velocity_rad_s, torque_nm as feedforward)
  kPosition,  ///< POSITION_CONTROL, Set_Input_Pos(position_rad, velocity and torque feedforward)
};

/// Controller gains an axis is given at enable (Set_Pos_Gain, Set_Vel_Gains), motor side as the
/// firmware's controller.config has them.
struct OdriveGains {
  float pos_gain = 0.0F;             ///< [(turn/s)/turn]; sent in position mode only
  float vel_gain = 0.0F;             ///< [N m/(turn/s)]
  float vel_integrator_gain = 0.0F;  ///< [N m/turn]
};

/// Fixed parameters of one ODrive axis.
struct OdriveDriveParams {
  std::uint32_t node_id = 0;                          ///< CANSimple node id (0..62; 63 is broadcast)
  double gear_ratio = 1.0;                            ///< motor turns per joint turn (finite, > 0)
  OdriveCommandMode mode = OdriveCommandMode::kTorque;  ///< control mode encode_enable selects
  /// Gains encode_enable sends before closing the loop; none = the drive's own configuration.
  std::optional<OdriveGains> gains{};
  /// Axis watchdog timeout set at set-up [ms] (1..60000; DriveSettings::timeout_ms).
  std::uint32_t watchdog_timeout_ms = 50;
  /// Endpoint ids (watchdog, controller gains) and the firmware version they belong to.
  odrive::EndpointIds endpoints{};
};

/// Diagnostics counters (read outside the loop).
struct OdriveDriveCounters {
  std::uint64_t feedback = 0;            ///< encoder estimates decoded (feedback_count)
  std::uint64_t heartbeats = 0;          ///< heartbeats decoded
  std::uint64_t status = 0;              ///< other drive -> host messages decoded (torques, errors, ...)
  std::uint64_t malformed = 0;           ///< frames on our node that could not be decoded
  std::uint64_t commands = 0;            ///< command frames encoded
  std::uint64_t clamped_commands = 0;    ///< commands whose int16 feedforward saturated
  std::uint64_t non_finite_commands = 0; ///< commands with NaN/inf, sent as zero torque / hold
  std::uint64_t foreign = 0;             ///< master-only commands to our node that we did not send
  std::uint64_t enable_sequences = 0;    ///< full enable sequences encoded (first round and resends)
};

class OdriveDrive final : public Drive {
 public:
  /// Throws ConfigError when node id or gear ratio is invalid (names the value and the range).
  explicit OdriveDrive(const OdriveDriveParams& params);

  /// Name of the protocol (drivers::protocols() row, `joints.<name>.protocol`).
  static constexpr std::string_view kProtocol = odrive::kProtocolName;
  std::string_view protocol() const noexcept override { return kProtocol; }
  std::uint32_t node_id() const noexcept override { return params_.node_id; }
  FrameResult handle(const can::Frame& frame) noexcept override;
  const JointState& state() const noexcept override { return state_; }
  std::uint64_t feedback_count() const noexcept override { return counters_.feedback; }

  /// Idempotent rounds. The first call after construction, encode_disable or encode_estop sends
  /// three frames: Clear_Errors, Set_Controller_Mode(mode, PASSTHROUGH), Set_Axis_State
  /// CLOSED_LOOP_CONTROL; with gains, Set_Pos_Gain (position mode) and Set_Vel_Gains go before
  /// the last. Later calls while not ready() send one remote Heartbeat request, and
  /// the three frames again only when a heartbeat after the enable shows IDLE with an axis error,
  /// or after kEnableRetryRounds rounds without ready(). Nothing once ready(), or when out holds
  /// fewer than three frames.
  std::size_t encode_enable(std::span<can::Frame> out) noexcept override;
  /// One frame: Set_Axis_State IDLE (motor unpowered); the next encode_enable starts over.
  std::size_t encode_disable(std::span<can::Frame> out) noexcept override;
  /// A heartbeat received after the latest enable round says CLOSED_LOOP_CONTROL.
  bool ready() const noexcept override;
  /// From the last heartbeat: an axis error -> kFault, CLOSED_LOOP_CONTROL -> kEnabled, another
  /// state -> kDisabled; kUnknown before the first heartbeat.
  PowerState power_state() const noexcept override;
  /// One frame in the configured mode; NaN/inf gives zero torque (torque, velocity mode) or a
  /// hold at the last measured position (position mode).
  std::size_t encode_command(const JointCommand& cmd, std::span<can::Frame> out) noexcept override;
  std::size_t max_frames_per_call() const noexcept override { return enable_frame_count(); }
  /// Frames encode_enable sends (it sends none into a shorter span): Clear_Errors,
  /// Set_Controller_Mode, the gains when the config sets them, Set_Axis_State.
  std::size_t enable_frame_count() const noexcept;
  /// The configured mode (torque, velocity or position target).
  CommandMode command_mode() const noexcept override;

  /// One frame: Estop (the axis disarms with ESTOP_REQUESTED until errors are cleared); the next
  /// encode_enable starts over.
  std::size_t encode_estop(std::span<can::Frame> out) noexcept;

  /// encode_enable rounds (about 10 ms each) without ready() before the full sequence is resent.
  static constexpr std::uint32_t kEnableRetryRounds = 20;
  /// error_code of a heartbeat whose lowest axis error bit is WATCHDOG_TIMER_EXPIRED (0x1000000).
  static constexpr std::uint8_t kWatchdogExpiredErrorCode = 25;
  /// One remote frame asking for a Get_ message (e.g. Get_Error, Get_Torques).
  std::size_t encode_request(odrive::Cmd cmd, std::span<can::Frame> out) noexcept;

  const OdriveDriveParams& params() const noexcept { return params_; }
  /// Positions arrive as float32 turns from an encoder CANSimple does not describe: 14 bits per
  /// motor turn is assumed (ODrive's common AS5047 / onboard encoders).
  double position_resolution_rad() const noexcept override;
  std::vector<can::PlannedFrame> planned_frames() const override;
  const OdriveDriveCounters& counters() const noexcept { return counters_; }
  /// Last heartbeat as decoded (axis error mask, axis state, procedure result, trajectory done).
  const odrive::Heartbeat& last_heartbeat() const noexcept { return heartbeat_; }
  /// Last Get_Error reply (active errors, disarm reason).
  const odrive::ErrorStatus& last_error_status() const noexcept { return error_status_; }

  /// error_code for an axis error mask: 0 for none, else 1 + the index of its lowest set bit.
  static std::uint8_t error_code_of(std::uint32_t axis_error) noexcept;

 private:
  FrameResult malformed() noexcept;  // counts the frame as malformed
  FrameResult take(const odrive::Message& message, std::int64_t stamp_ns) noexcept;
  can::Frame frame_of(const odrive::Message& message) const noexcept;
  odrive::Message command_message(const JointCommand& cmd) noexcept;

  OdriveDriveParams params_;
  double turns_per_rad_;  // gear_ratio / (2 pi)
  JointState state_{};
  odrive::Heartbeat heartbeat_{};
  odrive::ErrorStatus error_status_{};
  OdriveDriveCounters counters_{};
  // Enable rounds: whether the full sequence went out since the last disable/estop, rounds and
  // heartbeats since it did, and whether a heartbeat counted for it (not the first one straight
  // after the frames: it may have been on the wire before them).
  bool enable_sent_ = false;
  std::uint32_t rounds_since_enable_ = 0;
  std::uint32_t heartbeats_since_enable_ = 0;
  bool heartbeat_after_enable_ = false;
};

}  // namespace servoloop::drivers
