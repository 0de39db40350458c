#include "servoloop/sim/simulated_odrive_axis.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <string>
#include <type_traits>

#include "servoloop/core/error.hpp"
#include "json_fields.hpp"

namespace servoloop::sim {

namespace od = drivers::odrive;

namespace {

constexpr double kTwoPi = 2.0 * std::numbers::pi;
// controller.cpp: "vel_integrator_torque_ *= 0.99f" per control loop while the torque is limited.
constexpr double kSaturatedIntegratorDecay = 0.99;

void require(bool ok, const std::string& who, const char* what) {
  if (!ok) throw ConfigError(who + ": " + what);
}

bool positive_finite(float v) noexcept { return std::isfinite(v) && v > 0.0F; }

// Advance a cyclic deadline; after a stall, the next message is one period from now rather than
// a burst of the missed ones (the firmware compares against its last send time the same way).
bool due(std::int64_t period_ns, std::int64_t now_ns, std::int64_t& next_ns) noexcept {
  if (period_ns <= 0 || now_ns < next_ns) return false;
  next_ns += period_ns;
  if (next_ns <= now_ns) next_ns = now_ns + period_ns;
  return true;
}

}  // namespace

void validate(const SimulatedOdriveParams& p) {
  const std::string who = "simulated odrive axis " + std::to_string(p.node_id);
  require(p.node_id < od::kBroadcastNodeId, who, "node id out of range (accepted: 0..62; 63 is broadcast)");
  require(p.heartbeat_period_ns >= 0 && p.encoder_period_ns >= 0 && p.torques_period_ns >= 0, who,
          "cyclic message periods must be >= 0 ns (0 turns a message off)");
  require(p.watchdog_timeout_ns >= 0, who, "watchdog timeout must be >= 0 ns (0 disables it)");
  require(std::isfinite(p.pos_gain) && p.pos_gain >= 0.0F && std::isfinite(p.vel_gain) && p.vel_gain >= 0.0F &&
              std::isfinite(p.vel_integrator_gain) && p.vel_integrator_gain >= 0.0F,
          who, "gains must be finite and >= 0");
  require(positive_finite(p.vel_limit_turns_s) && positive_finite(p.current_limit_a) &&
              positive_finite(p.torque_constant_nm_per_a),
          who, "velocity limit, current limit and torque constant must be finite and > 0");
  require(p.vel_limit_tolerance >= 1.0F, who, "velocity limit tolerance must be >= 1 (infinity disables the overspeed error)");
  require(std::isfinite(p.bus_voltage_v) && std::isfinite(p.fet_temperature_c), who,
          "bus voltage and temperature must be finite");
}

SimulatedOdriveAxis::SimulatedOdriveAxis(const SimulatedOdriveParams& params, const DcMotorParams& motor,
                                         double position_rad)
    : params_(params), live_(params), plant_(motor, position_rad),
      turns_per_rad_(motor.gear_ratio / kTwoPi) {
  validate(params_);
  load_watchdog_config();
}

void SimulatedOdriveAxis::load_watchdog_config() noexcept {
  enable_watchdog_ = params_.watchdog_timeout_ns > 0;
  watchdog_timeout_s_ = static_cast<float>(static_cast<double>(params_.watchdog_timeout_ns) * 1e-9);
}

bool SimulatedOdriveAxis::timed_out() const noexcept {
  return (active_errors_ & od::bit(od::ErrorBit::kWatchdogTimerExpired)) != 0;
}

double SimulatedOdriveAxis::position_turns() const noexcept {
  return plant_.state().position_rad * turns_per_rad_ + offset_turns_;
}
double SimulatedOdriveAxis::velocity_turns_s() const noexcept { return plant_.state().velocity_rad_s * turns_per_rad_; }
double SimulatedOdriveAxis::position_rad() const noexcept { return position_turns() / turns_per_rad_; }

SimHandleResult SimulatedOdriveAxis::handle(const can::Frame& frame, std::int64_t /*now_ns*/,
                                            std::span<can::Frame> out) noexcept {
  SimHandleResult r;
  r.mine = !frame.extended && frame.id <= can::kMaxStandardId && od::node_of(frame.id) == params_.node_id;
  if (!r.mine) return r;
  ++counters_.rx_frames;
  // Every frame that reaches the axis feeds the watchdog (can_simple.cpp do_command()).
  since_feed_s_ = 0.0;
  od::DecodeError why{};
  const auto decoded = od::decode(frame, &why);
  if (!decoded) {
    ++(why == od::DecodeError::kUnsupported ? counters_.unsupported : counters_.malformed);
    return r;
  }
  if (const auto* sdo = std::get_if<od::RxSdo>(&decoded->message)) {
    if (!out.empty() && serve_sdo(*sdo, out[0])) {
      ++counters_.tx_frames;
      r.replies = 1;
    }
    return r;
  }
  if (const auto* req = std::get_if<od::Request>(&decoded->message)) {
    if (!out.empty() && make_message(req->cmd, out[0])) {
      ++counters_.requests;
      ++counters_.tx_frames;
      r.replies = 1;
    } else {
      ++counters_.unsupported;
    }
    return r;
  }
  act_on(decoded->message);
  return r;
}

void SimulatedOdriveAxis::act_on(const od::Message& message) noexcept {
  std::visit(
      [this](const auto& m) noexcept {
        using T = std::decay_t<decltype(m)>;
        if constexpr (std::is_same_v<T, od::SetAxisState>) {
          request_state(m.requested_state);
        } else if constexpr (std::is_same_v<T, od::SetControllerMode>) {
          const bool known_mode = m.control_mode >= 1 && m.control_mode <= 3;
          if (!known_mode || m.input_mode != static_cast<std::uint32_t>(od::InputMode::kPassthrough)) {
            ++counters_.unsupported;  // voltage control / filtered inputs are not simulated
          }
          if (known_mode) control_mode_ = static_cast<od::ControlMode>(m.control_mode);
          input_mode_ = m.input_mode;
          // control_mode_updated(): position control starts from where the axis is.
          if (control_mode_ == od::ControlMode::kPosition) input_pos_turns_ = position_turns();
        } else if constexpr (std::is_same_v<T, od::SetInputPos>) {
          ++counters_.inputs;
          input_pos_turns_ = m.input_pos_turns;
          input_vel_turns_s_ = m.vel_ff_turns_s;
          input_torque_nm_ = m.torque_ff_nm;
        } else if constexpr (std::is_same_v<T, od::SetInputVel>) {
          ++counters_.inputs;
          input_vel_turns_s_ = m.input_vel_turns_s;
          input_torque_nm_ = m.torque_ff_nm;
        } else if constexpr (std::is_same_v<T, od::SetInputTorque>) {
          ++counters_.inputs;
          input_torque_nm_ = m.input_torque_nm;
        } else if constexpr (std::is_same_v<T, od::SetLimits>) {
          if (positive_finite(m.velocity_limit_turns_s)) live_.vel_limit_turns_s = m.velocity_limit_turns_s;
          if (positive_finite(m.current_limit_a)) live_.current_limit_a = m.current_limit_a;
        } else if constexpr (std::is_same_v<T, od::SetPosGain>) {
          if (std::isfinite(m.pos_gain)) live_.pos_gain = m.pos_gain;
        } else if constexpr (std::is_same_v<T, od::SetVelGains>) {
          if (std::isfinite(m.vel_gain)) live_.vel_gain = m.vel_gain;
          if (std::isfinite(m.vel_integrator_gain)) live_.vel_integrator_gain = m.vel_integrator_gain;
        } else if constexpr (std::is_same_v<T, od::SetAbsolutePosition>) {
          offset_turns_ = m.position_turns - plant_.state().position_rad * turns_per_rad_;
          input_pos_turns_ = m.position_turns;  // the setpoint moves with the frame, so no jump
        } else if constexpr (std::is_same_v<T, od::Estop>) {
          ++counters_.estops;
          disarm(od::bit(od::ErrorBit::kEstopRequested));
        } else if constexpr (std::is_same_v<T, od::ClearErrors>) {
          ++counters_.clears;
          active_errors_ = 0;
          disarm_reason_ = 0;
        } else if constexpr (std::is_same_v<T, od::Reboot>) {
          if (m.action != 0) {
            ++counters_.unsupported;  // save / erase configuration: nothing persists here
            return;
          }
          ++counters_.reboots;
          reboot();
        } else {
          ++counters_.unsupported;  // drive -> host layouts addressed to the drive
        }
      },
      message);
}

bool SimulatedOdriveAxis::serve_sdo(const od::RxSdo& m, can::Frame& out) noexcept {
  // The endpoints this axis knows, as floats (the watchdog timeout, the controller gains) or the
  // one bool (enable_watchdog); writes land where the firmware keeps them (live_ for the gains,
  // as Set_Pos_Gain / Set_Vel_Gains do).
  const auto& ep = params_.endpoints;
  float* value = nullptr;
  if (m.endpoint_id == ep.watchdog_timeout_id) value = &watchdog_timeout_s_;
  else if (m.endpoint_id == ep.pos_gain_id) value = &live_.pos_gain;
  else if (m.endpoint_id == ep.vel_gain_id) value = &live_.vel_gain;
  else if (m.endpoint_id == ep.vel_integrator_gain_id) value = &live_.vel_integrator_gain;
  const bool is_enable = m.endpoint_id == ep.enable_watchdog_id;
  if (value == nullptr && !is_enable) {
    // 0.5's endpoint handler does nothing for an id it does not know ("default: return false");
    // a 0.6 axis is assumed to stay silent too, so the host's read times out naming the id.
    ++counters_.sdo_unknown;
    return false;
  }
  od::TxSdo reply;
  reply.endpoint_id = m.endpoint_id;
  reply.value_length = static_cast<std::uint8_t>(od::kSdoValueBytes);
  if (m.opcode == static_cast<std::uint8_t>(od::SdoOpcode::kWrite)) {
    const std::size_t need = value != nullptr ? 4 : 1;  // float32, bool
    if (m.value_length < need) {
      ++counters_.malformed;
      return false;
    }
    if (value != nullptr) {
      const float v = od::sdo_float(m.value);
      if (std::isfinite(v) && v >= 0.0F) *value = v;
    } else {
      enable_watchdog_ = m.value[0] != 0;
    }
    since_feed_s_ = 0.0;
    ++counters_.sdo_writes;
    // Only 0.6.11 and later confirm a write (ODriveResources can_param_access.py).
    if (params_.firmware < od::kFirstFirmwareConfirmingWrites) return false;
  } else if (m.opcode == static_cast<std::uint8_t>(od::SdoOpcode::kRead)) {
    ++counters_.sdo_reads;
  } else {
    ++counters_.unsupported;
    return false;
  }
  if (value != nullptr) {
    reply.value = od::sdo_write_float(0, *value).value;
  } else {
    reply.value = {};
    reply.value[0] = enable_watchdog_ ? 1 : 0;
  }
  od::encode(params_.node_id, od::Message{reply}, out);
  out.len = static_cast<std::uint8_t>(od::kFrameLength);
  return true;
}

void SimulatedOdriveAxis::request_state(std::uint32_t requested) noexcept {
  ++counters_.state_requests;
  if (requested == static_cast<std::uint32_t>(od::AxisState::kIdle)) {
    state_ = od::AxisState::kIdle;
    procedure_result_ = static_cast<std::uint8_t>(od::ProcedureResult::kSuccess);
  } else if (requested == static_cast<std::uint32_t>(od::AxisState::kClosedLoopControl)) {
    if (active_errors_ != 0) {
      ++counters_.refused_arms;  // the firmware will not arm over active errors
      procedure_result_ = static_cast<std::uint8_t>(od::ProcedureResult::kDisarmed);
      return;
    }
    if (state_ != od::AxisState::kClosedLoopControl) reset_controller();
    state_ = od::AxisState::kClosedLoopControl;
    procedure_result_ = static_cast<std::uint8_t>(od::ProcedureResult::kSuccess);
  } else {
    ++counters_.unsupported;  // calibration, homing, ...: not simulated
    procedure_result_ = static_cast<std::uint8_t>(od::ProcedureResult::kInvalidState);
  }
}

void SimulatedOdriveAxis::reset_controller() noexcept {
  // Arming starts from the present position with no feedforward, so it never jumps.
  input_pos_turns_ = position_turns();
  input_vel_turns_s_ = 0.0;
  input_torque_nm_ = 0.0;
  integrator_nm_ = 0.0;
  since_feed_s_ = 0.0;
}

void SimulatedOdriveAxis::reboot() noexcept {
  // Back to power-on: configuration from params (CAN changes are not saved), IDLE, no errors.
  // The encoder keeps its position (an absolute encoder, as on the ODrive S1/Pro onboard one).
  live_ = params_;
  load_watchdog_config();  // written over CAN but not saved: back to the start-up configuration
  state_ = od::AxisState::kIdle;
  control_mode_ = od::ControlMode::kPosition;
  input_mode_ = static_cast<std::uint32_t>(od::InputMode::kPassthrough);
  active_errors_ = 0;
  disarm_reason_ = 0;
  procedure_result_ = static_cast<std::uint8_t>(od::ProcedureResult::kSuccess);
  reset_controller();
  torque_setpoint_nm_ = 0.0;
  next_heartbeat_ns_ = next_encoder_ns_ = next_torques_ns_ = 0;
}

void SimulatedOdriveAxis::disarm(std::uint32_t error_bit) noexcept {
  active_errors_ |= error_bit;
  disarm_reason_ = error_bit;
  state_ = od::AxisState::kIdle;
  torque_setpoint_nm_ = 0.0;
}

double SimulatedOdriveAxis::controller_torque(double dt_s) noexcept {
  // Controller::update() of controller.cpp (fw-v0.5.6) in PASSTHROUGH input mode, in its order.
  const SimulatedOdriveParams& p = live_;
  const double vel = velocity_turns_s();
  const double vel_limit = p.vel_limit_turns_s;
  const double torque_limit = static_cast<double>(p.current_limit_a) * p.torque_constant_nm_per_a;
  // Setpoints are clamped to their limits before the loops see them.
  double torque = std::clamp(input_torque_nm_, -torque_limit, torque_limit);
  double vel_des = std::clamp(input_vel_turns_s_, -vel_limit, vel_limit);
  if (control_mode_ == od::ControlMode::kPosition) vel_des += p.pos_gain * (input_pos_turns_ - position_turns());
  vel_des = std::clamp(vel_des, -vel_limit, vel_limit);
  // The overspeed error is checked in every control mode (enable_overspeed_error).
  if (std::abs(vel) > static_cast<double>(p.vel_limit_tolerance) * vel_limit) {
    disarm(od::bit(od::ErrorBit::kVelocityLimitViolation));
    return 0.0;
  }
  if (control_mode_ == od::ControlMode::kTorque) {
    // enable_torque_mode_vel_limit: the velocity gain keeps the velocity inside the limit.
    torque = std::clamp(torque, (-vel_limit - vel) * p.vel_gain, (vel_limit - vel) * p.vel_gain);
    integrator_nm_ = 0.0;  // the firmware resets the integrator while it is not in use
    torque = std::clamp(torque, -torque_limit, torque_limit);
  } else {
    const double vel_error = vel_des - vel;
    torque += p.vel_gain * vel_error + integrator_nm_;
    const bool limited = std::abs(torque) > torque_limit;
    torque = std::clamp(torque, -torque_limit, torque_limit);
    // Anti-windup as the firmware's: while saturated the integrator decays by 0.99 per control
    // loop (kOdriveControlLoopHz, whatever our sub-step), else it integrates.
    if (limited) {
      integrator_nm_ *= std::pow(kSaturatedIntegratorDecay, dt_s * kOdriveControlLoopHz);
    } else {
      integrator_nm_ += p.vel_integrator_gain * dt_s * vel_error;
    }
  }
  return std::isfinite(torque) ? torque : 0.0;
}

std::size_t SimulatedOdriveAxis::step(double dt_s, std::int64_t now_ns, std::span<can::Frame> out) noexcept {
  if (enabled() && enable_watchdog_) {
    // As 0.5's watchdog_check(): a timeout of 0 with the watchdog enabled trips at the first
    // step without a frame.
    since_feed_s_ += dt_s;
    if (since_feed_s_ > static_cast<double>(watchdog_timeout_s_)) {
      ++counters_.watchdog_trips;
      disarm(od::bit(od::ErrorBit::kWatchdogTimerExpired));
    }
  }
  torque_setpoint_nm_ = enabled() ? controller_torque(dt_s) : 0.0;
  plant_.step(torque_setpoint_nm_ * plant_.params().gear_ratio, dt_s);
  return emit_cyclic(now_ns, out);
}

std::size_t SimulatedOdriveAxis::emit_cyclic(std::int64_t now_ns, std::span<can::Frame> out) noexcept {
  std::size_t n = 0;
  auto emit = [&](std::int64_t period, std::int64_t& next, od::Cmd cmd) noexcept {
    if (n < out.size() && due(period, now_ns, next) && make_message(cmd, out[n])) ++n;
  };
  emit(params_.heartbeat_period_ns, next_heartbeat_ns_, od::Cmd::kHeartbeat);
  emit(params_.encoder_period_ns, next_encoder_ns_, od::Cmd::kGetEncoderEstimates);
  emit(params_.torques_period_ns, next_torques_ns_, od::Cmd::kGetTorques);
  counters_.tx_frames += n;
  return n;
}

bool SimulatedOdriveAxis::make_message(od::Cmd cmd, can::Frame& out) const noexcept {
  const double kt = live_.torque_constant_nm_per_a;
  const double torque_estimate_nm = plant_.state().torque_nm / plant_.params().gear_ratio;
  od::Message m;
  switch (cmd) {
    case od::Cmd::kHeartbeat:
      // Trajectory done: no trajectory runs in passthrough, so it is always done.
      m = od::Heartbeat{active_errors_ | disarm_reason_, static_cast<std::uint8_t>(state_), procedure_result_, true};
      break;
    case od::Cmd::kGetError: m = od::ErrorStatus{active_errors_, disarm_reason_}; break;
    case od::Cmd::kGetEncoderEstimates:
      m = od::EncoderEstimates{static_cast<float>(position_turns()), static_cast<float>(velocity_turns_s())};
      break;
    case od::Cmd::kGetTorques:
      m = od::Torques{static_cast<float>(torque_setpoint_nm_), static_cast<float>(torque_estimate_nm)};
      break;
    case od::Cmd::kGetIq:
      m = od::Iq{static_cast<float>(torque_setpoint_nm_ / kt), static_cast<float>(torque_estimate_nm / kt)};
      break;
    case od::Cmd::kGetTemperature: m = od::Temperature{live_.fet_temperature_c, live_.fet_temperature_c}; break;
    case od::Cmd::kGetBusVoltageCurrent: {
      const double power_w = torque_estimate_nm * velocity_turns_s() * kTwoPi;
      m = od::BusVoltageCurrent{live_.bus_voltage_v, static_cast<float>(power_w / live_.bus_voltage_v)};
      break;
    }
    case od::Cmd::kGetPowers: {
      const double mech_w = torque_estimate_nm * velocity_turns_s() * kTwoPi;
      m = od::Powers{static_cast<float>(mech_w), static_cast<float>(mech_w)};
      break;
    }
    case od::Cmd::kGetVersion:
      m = od::Version{2,
                      params_.hardware.product_line,
                      params_.hardware.version,
                      params_.hardware.variant,
                      params_.firmware.major,
                      params_.firmware.minor,
                      params_.firmware.revision,
                      0};
      break;
    default: return false;
  }
  od::encode(params_.node_id, m, out);
  return true;
}

std::string SimulatedOdriveAxis::counters_json() const {
  const auto& c = counters_;
  std::string s = "{";
  append_counter(s, "rx", c.rx_frames, true);
  append_counter(s, "tx", c.tx_frames);
  append_counter(s, "malformed", c.malformed);
  append_counter(s, "unsupported", c.unsupported);
  append_counter(s, "inputs", c.inputs);
  append_counter(s, "state_requests", c.state_requests);
  append_counter(s, "refused_arms", c.refused_arms);
  append_counter(s, "requests", c.requests);
  append_counter(s, "watchdog_trips", c.watchdog_trips);
  append_counter(s, "estops", c.estops);
  append_counter(s, "clears", c.clears);
  append_counter(s, "reboots", c.reboots);
  append_counter(s, "sdo_reads", c.sdo_reads);
  append_counter(s, "sdo_writes", c.sdo_writes);
  append_counter(s, "sdo_unknown", c.sdo_unknown);
  append_counter(s, "watchdog_enabled", enable_watchdog_ ? 1 : 0);
  append_counter(s, "watchdog_timeout_us",
                 static_cast<std::uint64_t>(std::llround(static_cast<double>(watchdog_timeout_s_) * 1e6)));
  append_counter(s, "axis_state", static_cast<std::uint64_t>(state_));
  append_counter(s, "active_errors", active_errors_);
  return s + "}";
}

}  // namespace servoloop::sim
