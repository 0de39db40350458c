#include "servoloop/sim/simulated_mit_drive.hpp"

#include <algorithm>
#include <string>

#include "servoloop/core/error.hpp"

namespace servoloop::sim {

namespace mit = drivers::mit;

void validate(const SimulatedMitDriveParams& p) {
  const std::string who = "simulated mit drive " + std::to_string(p.node_id);
  if (p.node_id == 0 || p.node_id > 0xFF) {
    throw ConfigError(who + ": node id out of range (accepted: 1..255; replies carry it in one byte)");
  }
  if (p.reply_can_id > can::kMaxStandardId) {
    throw ConfigError(who + ": reply CAN id " + std::to_string(p.reply_can_id) +
                      " is not a standard id (accepted: 0..0x7FF)");
  }
  if (p.reply_format == mit::MitReplyFormat::kAuto) {
    throw ConfigError(who + ": reply format must be 6 or 8 bytes, not auto");
  }
  if (!p.limits.is_valid()) {
    throw ConfigError(who + ": limits must be finite with min < max for every field");
  }
  if (p.timeout_ns < 0) {
    throw ConfigError(who + ": timeout must be >= 0 ns (0 disables it)");
  }
}

SimulatedMitDrive::SimulatedMitDrive(const SimulatedMitDriveParams& params, const DcMotorParams& motor,
                                     double position_rad)
    : params_(params), plant_(motor, position_rad) {
  validate(params_);
}

can::Frame SimulatedMitDrive::make_reply() const noexcept {
  mit::MitReply r;
  r.motor_id = static_cast<std::uint8_t>(params_.node_id);
  r.position_rad = position_rad();
  r.velocity_rad_s = velocity_rad_s();
  r.torque_nm = torque_nm();
  r.temperature_c = params_.temperature_c;
  r.error_code = 0;
  can::Frame f;
  f.id = params_.reply_can_id;
  f.len = static_cast<std::uint8_t>(mit::encode_reply(
      params_.limits, r, params_.reply_format,
      std::span<std::uint8_t, mit::kLongReplyLength>(f.data.data(), mit::kLongReplyLength)));
  return f;
}

bool SimulatedMitDrive::handle(const can::Frame& frame, can::Frame& reply) noexcept {
  if (frame.extended || frame.id != params_.node_id) return false;
  ++counters_.rx_frames;
  if (frame.rtr || frame.fd || frame.len != mit::kCommandLength) {
    ++counters_.malformed;
    return false;
  }
  // The firmware packs the reply from the state at receipt, then acts on the frame.
  reply = make_reply();
  ++counters_.tx_frames;
  act_on(frame);
  return true;
}

void SimulatedMitDrive::act_on(const can::Frame& frame) noexcept {
  const auto data = frame.payload();
  if (const auto special = mit::decode_special(data)) {
    switch (*special) {
      case mit::MitSpecial::kEnterMotorMode:
        ++counters_.enters;
        // Entering starts from a zero command, so a stale command never kicks the motor.
        if (!enabled_) command_ = mit::MitCommand{};
        enabled_ = true;
        timed_out_ = false;
        since_command_s_ = 0.0;
        break;
      case mit::MitSpecial::kExitMotorMode:
        ++counters_.exits;
        enabled_ = false;
        timed_out_ = false;
        command_ = mit::MitCommand{};
        break;
      case mit::MitSpecial::kSetZero:
        ++counters_.zeros;
        zero_offset_rad_ = plant_.state().position_rad;
        break;
    }
    return;
  }
  if (const auto cmd = mit::decode_command(params_.limits, data)) {
    ++counters_.commands;
    command_ = *cmd;
    since_command_s_ = 0.0;
    timed_out_ = false;
  }
}

double SimulatedMitDrive::impedance_torque() const noexcept {
  const mit::MitCommand& c = command_;
  const double tau = c.kp_nm_per_rad * (c.position_rad - position_rad()) +
                     c.kd_nm_s_per_rad * (c.velocity_rad_s - velocity_rad_s()) + c.torque_nm;
  return std::clamp(tau, params_.limits.t_min, params_.limits.t_max);
}

void SimulatedMitDrive::step(double dt_s) noexcept {
  if (enabled_ && !timed_out_ && params_.timeout_ns > 0) {
    since_command_s_ += dt_s;
    if (since_command_s_ * 1e9 > static_cast<double>(params_.timeout_ns)) {
      timed_out_ = true;
      command_ = mit::MitCommand{};
      ++counters_.timeouts;
    }
  }
  plant_.step(enabled_ ? impedance_torque() : 0.0, dt_s);
}

}  // namespace servoloop::sim
