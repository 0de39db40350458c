#pragma once
// MitDrive: the host side of one MIT-mode actuator (CubeMars AK series, Mini Cheetah) behind the
// Drive interface. Commands go out on the node id; replies are recognised by their CAN id (the
// drive's "master" id, 0 by default) and byte 0 (the motor id). Every method is noexcept and
// allocation-free; bad input is counted, never thrown.
#include <cstddef>
#include <cstdint>
#include <span>
#include <string_view>

#include "servoloop/can/frame.hpp"
#include "servoloop/drivers/drive.hpp"
#include "servoloop/drivers/mit_codec.hpp"

namespace servoloop::drivers {

/// Accept replies on any standard CAN id (route by byte 0 alone).
inline constexpr std::uint32_t kMitAnyReplyId = 0xFFFFFFFFU;

/// Fixed parameters of one MIT drive.
struct MitDriveParams {
  std::uint32_t node_id = 1;                           ///< command CAN id = motor id (1..0x7FF)
  mit::MitLimits limits{};                             ///< ranges the drive is configured with
  std::uint32_t reply_can_id = mit::kDefaultReplyId;   ///< CAN id replies arrive on, or kMitAnyReplyId
  mit::MitReplyFormat reply_format = mit::MitReplyFormat::kAuto;  ///< reply length(s) accepted
};

/// Diagnostics counters (read outside the loop).
struct MitDriveCounters {
  std::uint64_t feedback = 0;            ///< valid replies decoded
  std::uint64_t malformed = 0;           ///< frames addressed to us that could not be decoded
  std::uint64_t commands = 0;            ///< command frames encoded (incl. zero-torque ones)
  std::uint64_t clamped_commands = 0;    ///< commands with at least one field clamped into range
  std::uint64_t non_finite_commands = 0; ///< commands with a NaN/inf field, sent as zero torque
  std::uint64_t foreign = 0;             ///< frames on the motor's command id from another sender
};

class MitDrive final : public Drive {
 public:
  /// Throws ConfigError when node id, reply id or limits are invalid (names the value).
  explicit MitDrive(const MitDriveParams& params);

  /// Name of the protocol (drivers::protocols() row, `joints.<name>.protocol`).
  static constexpr std::string_view kProtocol = mit::kProtocolName;
  std::string_view protocol() const noexcept override { return kProtocol; }
  std::uint32_t node_id() const noexcept override { return params_.node_id; }
  FrameResult handle(const can::Frame& frame) noexcept override;
  const JointState& state() const noexcept override { return state_; }
  std::uint64_t feedback_count() const noexcept override { return counters_.feedback; }

  /// One frame: enter motor mode.
  std::size_t encode_enable(std::span<can::Frame> out) noexcept override;
  /// Two frames: a zero-torque command, then exit motor mode (only the exit if out holds one).
  std::size_t encode_disable(std::span<can::Frame> out) noexcept override;
  /// One command frame, clamped into the model's ranges; NaN/inf fields give zero torque.
  std::size_t encode_command(const JointCommand& cmd, std::span<can::Frame> out) noexcept override;
  std::size_t max_frames_per_call() const noexcept override { return 2; }
  /// MIT mode is an impedance loop in the drive: kd damps and kp holds without host feedback.
  bool drive_side_gains() const noexcept override { return true; }

  /// One frame: make the present position the drive's zero.
  std::size_t encode_set_zero(std::span<can::Frame> out) noexcept;

  const MitDriveParams& params() const noexcept { return params_; }
  /// One step of the 16-bit position field over the model's range.
  double position_resolution_rad() const noexcept override;
  std::vector<can::PlannedFrame> planned_frames() const override;
  const MitDriveCounters& counters() const noexcept { return counters_; }
  /// Last decoded reply as the codec saw it (motor id, raw temperature, error code).
  const mit::MitReply& last_reply() const noexcept { return last_reply_; }

 private:
  bool is_reply_id(const can::Frame& frame) const noexcept;
  bool is_command_id(const can::Frame& frame) const noexcept;
  bool accepts_length(std::size_t len) const noexcept;
  can::Frame special_frame(mit::MitSpecial special) const noexcept;
  can::Frame command_frame(const mit::Command& cmd) noexcept;

  MitDriveParams params_;
  JointState state_{};
  mit::MitReply last_reply_{};
  MitDriveCounters counters_{};
};

}  // namespace servoloop::drivers
