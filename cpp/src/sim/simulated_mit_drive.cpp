#include "servoloop/sim/simulated_mit_drive.hpp"

#include <algorithm>
#include <cmath>
#include <string>

#include "servoloop/core/error.hpp"
#include "json_fields.hpp"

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

SimulatedMitDrive::SimulatedMitDrive(const SimulatedMitDriveParams& params, RobotPlant& robot, std::size_t joint)
    : params_(params), plant_(DcMotorParams{}), robot_(&robot), joint_(joint) {
  validate(params_);
  if (joint >= robot.size()) {
    throw ConfigError("simulated mit drive " + std::to_string(params.node_id) + ": robot joint " +
                      std::to_string(joint) + " does not exist (accepted: 0.." + std::to_string(robot.size() - 1) + ")");
  }
}

double SimulatedMitDrive::plant_position_rad() const noexcept {
  return robot_ ? robot_->q()[static_cast<Eigen::Index>(joint_)] : plant_.state().position_rad;
}

double SimulatedMitDrive::velocity_rad_s() const noexcept {
  return robot_ ? robot_->qd()[static_cast<Eigen::Index>(joint_)] : plant_.state().velocity_rad_s;
}

double SimulatedMitDrive::torque_nm() const noexcept {
  return robot_ ? robot_->tau()[static_cast<Eigen::Index>(joint_)] : plant_.state().torque_nm;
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
        if (!enabled_) command_ = mit::Command{};
        enabled_ = true;
        timed_out_ = false;
        since_command_s_ = 0.0;
        break;
      case mit::MitSpecial::kExitMotorMode:
        ++counters_.exits;
        enabled_ = false;
        timed_out_ = false;
        command_ = mit::Command{};
        break;
      case mit::MitSpecial::kSetZero:
        ++counters_.zeros;
        zero_offset_rad_ = plant_position_rad();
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
  const mit::Command& c = command_;
  const double tau = c.kp_nm_per_rad * (c.position_rad - position_rad()) +
                     c.kd_nm_s_per_rad * (c.velocity_rad_s - velocity_rad_s()) + c.torque_nm;
  return std::clamp(tau, params_.limits.t_min, params_.limits.t_max);
}

void SimulatedMitDrive::step(double dt_s) noexcept {
  if (enabled_ && !timed_out_ && params_.timeout_ns > 0) {
    since_command_s_ += dt_s;
    if (since_command_s_ * 1e9 > static_cast<double>(params_.timeout_ns)) {
      timed_out_ = true;
      command_ = mit::Command{};
      ++counters_.timeouts;
    }
  }
  const double tau = enabled_ ? impedance_torque() : 0.0;
  if (robot_) {
    robot_->set_torque(joint_, tau);  // the runner integrates the robot once all joints are set
  } else {
    plant_.step(tau, dt_s);
  }
}

SimHandleResult SimulatedMitDrive::handle(const can::Frame& frame, std::int64_t /*now_ns*/,
                                          std::span<can::Frame> out) noexcept {
  SimHandleResult r;
  r.mine = !frame.extended && frame.id == params_.node_id;
  if (r.mine && !out.empty() && handle(frame, out[0])) r.replies = 1;
  return r;
}

std::size_t SimulatedMitDrive::step(double dt_s, std::int64_t /*now_ns*/, std::span<can::Frame> /*out*/) noexcept {
  step(dt_s);
  return 0;
}

std::string SimulatedMitDrive::counters_json() const {
  const auto& c = counters_;
  std::string s = "{";
  append_counter(s, "rx", c.rx_frames, true);
  append_counter(s, "tx", c.tx_frames);
  append_counter(s, "malformed", c.malformed);
  append_counter(s, "commands", c.commands);
  append_counter(s, "enters", c.enters);
  append_counter(s, "exits", c.exits);
  append_counter(s, "zeros", c.zeros);
  append_counter(s, "timeouts", c.timeouts);
  return s + "}";
}

}  // namespace servoloop::sim
