#include "servoloop/drivers/mit_drive.hpp"

#include <string>

#include "servoloop/core/error.hpp"

namespace servoloop::drivers {

namespace {

mit::Command to_mit(const JointCommand& c) noexcept {
  return mit::Command{c.position_rad, c.velocity_rad_s, c.kp_nm_per_rad, c.kd_nm_s_per_rad, c.torque_nm};
}

void validate(const MitDriveParams& p) {
  // Byte 0 of a reply carries the motor id in 8 bits, so larger ids could never be routed.
  if (p.node_id == 0 || p.node_id > 0xFF) {
    throw ConfigError("mit drive: node id " + std::to_string(p.node_id) +
                      " is out of range (accepted: 1..255; replies carry it in one byte)");
  }
  if (p.reply_can_id != kMitAnyReplyId && p.reply_can_id > can::kMaxStandardId) {
    throw ConfigError("mit drive " + std::to_string(p.node_id) + ": reply CAN id " +
                      std::to_string(p.reply_can_id) +
                      " is not a standard id (accepted: 0..0x7FF, or any)");
  }
  if (!p.limits.is_valid()) {
    throw ConfigError("mit drive " + std::to_string(p.node_id) +
                      ": limits must be finite with min < max for position, velocity, kp, kd and torque");
  }
}

}  // namespace

MitDrive::MitDrive(const MitDriveParams& params) : params_(params) { validate(params_); }

bool MitDrive::is_reply_id(const can::Frame& frame) const noexcept {
  if (frame.extended) return false;
  return params_.reply_can_id == kMitAnyReplyId || frame.id == params_.reply_can_id;
}

bool MitDrive::accepts_length(std::size_t len) const noexcept {
  switch (params_.reply_format) {
    case mit::MitReplyFormat::kShort6: return len == mit::kShortReplyLength;
    case mit::MitReplyFormat::kLong8: return len == mit::kLongReplyLength;
    case mit::MitReplyFormat::kAuto: return len == mit::kShortReplyLength || len == mit::kLongReplyLength;
  }
  return false;
}

bool MitDrive::is_command_id(const can::Frame& frame) const noexcept {
  // Only the master sends on the motor's own id; where replies share that id (or any id is a
  // reply id) a command cannot be told from a reply, so none is called foreign.
  return !frame.extended && !frame.rtr && frame.id == params_.node_id && params_.reply_can_id != kMitAnyReplyId &&
         params_.reply_can_id != params_.node_id;
}

FrameResult MitDrive::handle(const can::Frame& frame) noexcept {
  if (is_command_id(frame)) {
    ++counters_.foreign;
    return FrameResult::kForeign;
  }
  // A frame nobody can attribute (other id, remote request, empty) belongs to someone else;
  // only a frame that names this motor in byte 0 can be malformed *for us*.
  if (!is_reply_id(frame) || frame.rtr || frame.len == 0) return FrameResult::kNotMine;
  if (frame.data[0] != params_.node_id) return FrameResult::kNotMine;
  const auto reply = (frame.fd || !accepts_length(frame.len))
                         ? std::nullopt
                         : mit::decode_reply(params_.limits, frame.payload());
  if (!reply) {
    ++counters_.malformed;
    return FrameResult::kMalformed;
  }
  last_reply_ = *reply;
  state_.position_rad = reply->position_rad;
  state_.velocity_rad_s = reply->velocity_rad_s;
  state_.torque_nm = reply->torque_nm;
  if (reply->has_status) {
    state_.temperature_c = static_cast<double>(reply->temperature_c);
    state_.error_code = reply->error_code;
  }
  state_.stamp_ns = frame.timestamp_ns;
  ++counters_.feedback;
  return FrameResult::kFeedback;
}

can::Frame MitDrive::special_frame(mit::MitSpecial special) const noexcept {
  can::Frame f;
  f.id = params_.node_id;
  f.len = static_cast<std::uint8_t>(mit::kCommandLength);
  mit::encode_special(special, std::span<std::uint8_t, mit::kCommandLength>(f.data.data(), mit::kCommandLength));
  return f;
}

can::Frame MitDrive::command_frame(const mit::Command& cmd) noexcept {
  can::Frame f;
  f.id = params_.node_id;
  f.len = static_cast<std::uint8_t>(mit::kCommandLength);
  const mit::EncodeResult r = mit::encode_command(
      params_.limits, cmd, std::span<std::uint8_t, mit::kCommandLength>(f.data.data(), mit::kCommandLength));
  ++counters_.commands;
  if (r.clamped != 0) ++counters_.clamped_commands;
  if (r.non_finite) ++counters_.non_finite_commands;
  return f;
}

std::size_t MitDrive::encode_enable(std::span<can::Frame> out) noexcept {
  if (out.empty()) return 0;
  out[0] = special_frame(mit::MitSpecial::kEnterMotorMode);
  return 1;
}

std::size_t MitDrive::encode_disable(std::span<can::Frame> out) noexcept {
  if (out.empty()) return 0;
  // The exit frame is what actually unpowers the motor, so it wins when there is room for one.
  if (out.size() == 1) {
    out[0] = special_frame(mit::MitSpecial::kExitMotorMode);
    return 1;
  }
  out[0] = command_frame(mit::Command{});
  out[1] = special_frame(mit::MitSpecial::kExitMotorMode);
  return 2;
}

std::size_t MitDrive::encode_command(const JointCommand& cmd, std::span<can::Frame> out) noexcept {
  if (out.empty()) return 0;
  out[0] = command_frame(to_mit(cmd));
  return 1;
}

std::size_t MitDrive::encode_set_zero(std::span<can::Frame> out) noexcept {
  if (out.empty()) return 0;
  out[0] = special_frame(mit::MitSpecial::kSetZero);
  return 1;
}

double MitDrive::position_resolution_rad() const noexcept {
  constexpr double kSteps = 65535.0;  // 16-bit position field
  return (params_.limits.p_max - params_.limits.p_min) / kSteps;
}

// A command and its reply every cycle; an accepted reply of either length is planned at 8 bytes.
std::vector<can::PlannedFrame> MitDrive::planned_frames() const {
  const std::size_t reply = params_.reply_format == mit::MitReplyFormat::kShort6 ? mit::kShortReplyLength
                                                                                  : mit::kLongReplyLength;
  return {{"MIT command", {.len = static_cast<std::uint8_t>(mit::kCommandLength)}, 1.0, 0.0},
          {"MIT reply", {.len = static_cast<std::uint8_t>(reply)}, 1.0, 0.0}};
}

}  // namespace servoloop::drivers
