#include "servoloop/drivers/odrive_drive.hpp"

#include <bit>
#include <cmath>
#include <numbers>
#include <string>
#include <type_traits>

#include "servoloop/core/error.hpp"

namespace servoloop::drivers {

namespace od = odrive;

namespace {

void validate(const OdriveDriveParams& p) {
  if (p.watchdog_timeout_ms == 0 || p.watchdog_timeout_ms > 60000) {
    throw ConfigError("odrive drive " + std::to_string(p.node_id) + ": watchdog timeout " +
                      std::to_string(p.watchdog_timeout_ms) + " ms is invalid (accepted: 1..60000 ms)");
  }
  if (p.node_id >= od::kBroadcastNodeId) {
    throw ConfigError("odrive drive: node id " + std::to_string(p.node_id) +
                      " is out of range (accepted: 0..62; 63 is CANSimple's broadcast id)");
  }
  if (!std::isfinite(p.gear_ratio) || p.gear_ratio <= 0.0) {
    throw ConfigError("odrive drive " + std::to_string(p.node_id) + ": gear ratio " +
                      std::to_string(p.gear_ratio) + " is invalid (accepted: finite, > 0 motor turns per joint turn)");
  }
  if (const auto& g = p.gains) {
    for (const float gain : {g->pos_gain, g->vel_gain, g->vel_integrator_gain}) {
      if (!std::isfinite(gain) || gain < 0.0F) {
        throw ConfigError("odrive drive " + std::to_string(p.node_id) + ": gain " + std::to_string(gain) +
                          " is invalid (accepted: finite, >= 0)");
      }
    }
  }
}

od::ControlMode control_mode_of(OdriveCommandMode m) noexcept {
  switch (m) {
    case OdriveCommandMode::kTorque: return od::ControlMode::kTorque;
    case OdriveCommandMode::kVelocity: return od::ControlMode::kVelocity;
    case OdriveCommandMode::kPosition: return od::ControlMode::kPosition;
  }
  return od::ControlMode::kTorque;
}

bool finite(const JointCommand& c) noexcept {
  return std::isfinite(c.position_rad) && std::isfinite(c.velocity_rad_s) && std::isfinite(c.torque_nm);
}

}  // namespace

OdriveDrive::OdriveDrive(const OdriveDriveParams& params)
    : params_(params), turns_per_rad_(params.gear_ratio / (2.0 * std::numbers::pi)) {
  validate(params_);
}

std::uint8_t OdriveDrive::error_code_of(std::uint32_t axis_error) noexcept {
  return axis_error == 0 ? std::uint8_t{0} : static_cast<std::uint8_t>(1 + std::countr_zero(axis_error));
}

FrameResult OdriveDrive::handle(const can::Frame& frame) noexcept {
  if (frame.extended || frame.id > can::kMaxStandardId || od::node_of(frame.id) != params_.node_id) {
    return FrameResult::kNotMine;
  }
  // A data frame on a command only a master sends, which we did not send (a bus does not hand a
  // socket its own frames): a second master, or another process, commands this axis.
  if (!frame.rtr && !frame.fd) {
    const auto cmd = od::cmd_from_bits(od::cmd_bits_of(frame.id));
    if (cmd && od::is_master_command(*cmd)) {
      ++counters_.foreign;
      return FrameResult::kForeign;
    }
  }
  od::DecodeError why{};
  const auto decoded = od::decode(frame, &why);
  if (!decoded) {
    // SDO replies and the like are valid traffic we do not read; everything else is broken.
    if (why == od::DecodeError::kUnsupported) return FrameResult::kNotMine;
    return malformed();
  }
  return take(decoded->message, frame.timestamp_ns);
}

namespace {

// NaN/inf bit patterns are valid float32 on the wire but never a measurement.
template <class... T>
bool finite(T... values) noexcept {
  return (std::isfinite(values) && ...);
}

}  // namespace

FrameResult OdriveDrive::malformed() noexcept {
  ++counters_.malformed;
  return FrameResult::kMalformed;
}

FrameResult OdriveDrive::take(const od::Message& message, std::int64_t stamp_ns) noexcept {
  const double rad_per_turn = 1.0 / turns_per_rad_;
  if (const auto* e = std::get_if<od::EncoderEstimates>(&message)) {
    if (!finite(e->pos_turns, e->vel_turns_s)) return malformed();
    state_.position_rad = static_cast<double>(e->pos_turns) * rad_per_turn;
    state_.velocity_rad_s = static_cast<double>(e->vel_turns_s) * rad_per_turn;
    state_.stamp_ns = stamp_ns;
    ++counters_.feedback;
    return FrameResult::kFeedback;
  }
  if (const auto* h = std::get_if<od::Heartbeat>(&message)) {
    heartbeat_ = *h;
    // The first heartbeat after the enable frames may have been on the wire before them; any
    // later one, or one after a later round, reflects them.
    ++heartbeats_since_enable_;
    if (enable_sent_ && (rounds_since_enable_ > 0 || heartbeats_since_enable_ > 1)) heartbeat_after_enable_ = true;
    state_.error_code = error_code_of(h->axis_error);
    ++counters_.heartbeats;
    return FrameResult::kFeedback;
  }
  if (const auto* t = std::get_if<od::Torques>(&message)) {
    if (!finite(t->estimate_nm)) return malformed();
    state_.torque_nm = static_cast<double>(t->estimate_nm) * params_.gear_ratio;
  } else if (const auto* temp = std::get_if<od::Temperature>(&message)) {
    if (!finite(temp->fet_c)) return malformed();
    state_.temperature_c = static_cast<double>(temp->fet_c);
  } else if (const auto* s = std::get_if<od::ErrorStatus>(&message)) {
    error_status_ = *s;
  } else if (!std::holds_alternative<od::BusVoltageCurrent>(message) && !std::holds_alternative<od::Iq>(message) &&
             !std::holds_alternative<od::Powers>(message) && !std::holds_alternative<od::Version>(message)) {
    return FrameResult::kNotMine;  // SDO replies (set-up reads them) and requests by other tools
  }
  ++counters_.status;
  return FrameResult::kFeedback;
}

can::Frame OdriveDrive::frame_of(const od::Message& message) const noexcept {
  can::Frame f;
  od::encode(params_.node_id, message, f);
  return f;
}

od::Message OdriveDrive::command_message(const JointCommand& c) noexcept {
  ++counters_.commands;
  const double motor_nm_per_joint_nm = 1.0 / params_.gear_ratio;
  const bool ok = finite(c);
  if (!ok) ++counters_.non_finite_commands;
  switch (params_.mode) {
    case OdriveCommandMode::kTorque:
      return od::SetInputTorque{ok ? static_cast<float>(c.torque_nm * motor_nm_per_joint_nm) : 0.0F};
    case OdriveCommandMode::kVelocity:
      if (!ok) return od::SetInputVel{};
      return od::SetInputVel{static_cast<float>(c.velocity_rad_s * turns_per_rad_),
                             static_cast<float>(c.torque_nm * motor_nm_per_joint_nm)};
    case OdriveCommandMode::kPosition: break;
  }
  if (!ok) return od::SetInputPos{static_cast<float>(state_.position_rad * turns_per_rad_), 0.0F, 0.0F};
  const od::SetInputPos m{static_cast<float>(c.position_rad * turns_per_rad_),
                          static_cast<float>(c.velocity_rad_s * turns_per_rad_),
                          static_cast<float>(c.torque_nm * motor_nm_per_joint_nm)};
  bool vel_sat = false, torque_sat = false;
  od::scaled_i16(m.vel_ff_turns_s, &vel_sat);
  od::scaled_i16(m.torque_ff_nm, &torque_sat);
  if (vel_sat || torque_sat) ++counters_.clamped_commands;
  return m;
}

bool OdriveDrive::ready() const noexcept {
  return heartbeat_after_enable_ && heartbeat_.axis_state == static_cast<std::uint8_t>(od::AxisState::kClosedLoopControl);
}

PowerState OdriveDrive::power_state() const noexcept {
  if (counters_.heartbeats == 0) return PowerState::kUnknown;
  if (heartbeat_.axis_error != 0) return PowerState::kFault;
  if (heartbeat_.axis_state == static_cast<std::uint8_t>(od::AxisState::kClosedLoopControl)) {
    return PowerState::kEnabled;
  }
  return PowerState::kDisabled;
}

std::size_t OdriveDrive::encode_enable(std::span<can::Frame> out) noexcept {
  if (out.size() < enable_frame_count() || ready()) return 0;
  // Set_Axis_State restarts the closed loop (setpoint, integrator), so it goes out again only
  // when the drive evidently did not take it: it disarmed with an error, or never answered.
  const bool refused = heartbeat_after_enable_ && heartbeat_.axis_error != 0 &&
                       heartbeat_.axis_state == static_cast<std::uint8_t>(od::AxisState::kIdle);
  if (enable_sent_ && !refused && rounds_since_enable_ < kEnableRetryRounds) {
    ++rounds_since_enable_;
    // 0.5 ignores a remote Heartbeat (can_simple.cpp); then the cyclic one (100 ms) answers.
    out[0] = od::request(params_.node_id, od::Cmd::kHeartbeat);
    return 1;
  }
  enable_sent_ = true;
  rounds_since_enable_ = 0;
  heartbeats_since_enable_ = 0;
  heartbeat_after_enable_ = false;
  ++counters_.enable_sequences;
  out[0] = frame_of(od::ClearErrors{});
  out[1] = frame_of(od::SetControllerMode{static_cast<std::uint32_t>(control_mode_of(params_.mode)),
                                          static_cast<std::uint32_t>(od::InputMode::kPassthrough)});
  std::size_t n = 2;
  if (const auto& g = params_.gains) {
    if (params_.mode == OdriveCommandMode::kPosition) out[n++] = frame_of(od::SetPosGain{g->pos_gain});
    out[n++] = frame_of(od::SetVelGains{g->vel_gain, g->vel_integrator_gain});
  }
  out[n++] = frame_of(od::SetAxisState{static_cast<std::uint32_t>(od::AxisState::kClosedLoopControl)});
  return n;
}

std::size_t OdriveDrive::enable_frame_count() const noexcept {
  if (!params_.gains) return 3;
  return params_.mode == OdriveCommandMode::kPosition ? 5 : 4;  // Set_Pos_Gain, Set_Vel_Gains
}

CommandMode OdriveDrive::command_mode() const noexcept {
  switch (params_.mode) {
    case OdriveCommandMode::kPosition: return CommandMode::kPosition;
    case OdriveCommandMode::kVelocity: return CommandMode::kVelocity;
    case OdriveCommandMode::kTorque: break;
  }
  return CommandMode::kTorque;
}

std::size_t OdriveDrive::encode_disable(std::span<can::Frame> out) noexcept {
  if (out.empty()) return 0;
  enable_sent_ = false;
  heartbeat_after_enable_ = false;
  out[0] = frame_of(od::SetAxisState{static_cast<std::uint32_t>(od::AxisState::kIdle)});
  return 1;
}

std::size_t OdriveDrive::encode_command(const JointCommand& cmd, std::span<can::Frame> out) noexcept {
  if (out.empty()) return 0;
  out[0] = frame_of(command_message(cmd));
  return 1;
}

std::size_t OdriveDrive::encode_estop(std::span<can::Frame> out) noexcept {
  if (out.empty()) return 0;
  enable_sent_ = false;
  heartbeat_after_enable_ = false;
  out[0] = frame_of(od::Estop{});
  return 1;
}

std::size_t OdriveDrive::encode_request(od::Cmd cmd, std::span<can::Frame> out) noexcept {
  if (out.empty()) return 0;
  out[0] = od::request(params_.node_id, cmd);
  return 1;
}

double OdriveDrive::position_resolution_rad() const noexcept {
  constexpr double kCountsPerTurn = 16384.0;  // 14-bit encoder, assumed (CANSimple does not say)
  return 2.0 * std::numbers::pi / kCountsPerTurn / params_.gear_ratio;
}

// The cycle's input message, the encoder estimates the drive must send once per cycle (see the
// header), and its heartbeat at the firmware's default heartbeat_msg_rate_ms of 100 ms (ODrive
// 0.6 can.config; CANSimple).
std::vector<can::PlannedFrame> OdriveDrive::planned_frames() const {
  constexpr double kHeartbeatPerSecond = 1000.0 / 100.0;
  const od::Message input = params_.mode == OdriveCommandMode::kTorque     ? od::Message{od::SetInputTorque{}}
                            : params_.mode == OdriveCommandMode::kVelocity ? od::Message{od::SetInputVel{}}
                                                                           : od::Message{od::SetInputPos{}};
  auto len = [this](const od::Message& m) { return frame_of(m).len; };
  return {{"ODrive input", {.len = len(input)}, 1.0, 0.0},
          {"ODrive Get_Encoder_Estimates", {.len = len(od::EncoderEstimates{})}, 1.0, 0.0},
          {"ODrive Heartbeat", {.len = len(od::Heartbeat{})}, 0.0, kHeartbeatPerSecond}};
}

}  // namespace servoloop::drivers
