// SimulatedCia402Drive: construction, frames in (dispatch by COB-ID) and out, and the periodic
// step (heartbeat, command timeout, plant, event-timer TPDOs). The other jobs are in
// simulated_cia402_{dictionary,sdo,pdo_nmt,state_machine}.cpp.
#include "servoloop/sim/simulated_cia402_drive.hpp"

#include <algorithm>
#include <cmath>
#include <string>

#include "json_fields.hpp"
#include "servoloop/core/error.hpp"
#include "simulated_cia402_objects.hpp"

namespace servoloop::sim {

namespace co = drivers::canopen;
namespace c402 = drivers::cia402;
using c402::State;
using namespace cia402_detail;

void validate(const SimulatedCia402DriveParams& p) {
  const std::string who = "simulated cia402 drive " + std::to_string(p.node_id);
  if (!co::is_valid_node_id(p.node_id)) throw ConfigError(who + ": node id out of range (accepted: 1..127)");
  if (p.encoder_increments == 0 || p.gear_motor_revs == 0 || p.gear_shaft_revs == 0 || p.rated_torque_mnm == 0) {
    throw ConfigError(who + ": encoder increments, gear revolutions and rated torque must be > 0");
  }
  if (p.max_torque_per_mille > 32767) {
    throw ConfigError(who + ": max torque must be <= 32767 per mille (it is compared with INTEGER16 torques)");
  }
  if (p.heartbeat_consumers > SimulatedCia402Drive::kHeartbeatConsumers) {
    throw ConfigError(who + ": " + std::to_string(p.heartbeat_consumers) +
                      " heartbeat consumer entries (accepted: 0..4, 0 = no 1016h)");
  }
  if (p.abort_connection_option > 3 || p.quick_stop_option > 8) {
    throw ConfigError(who + ": abort connection option (6007h) must be <= 3 and quick stop option (605Ah) <= 8");
  }
  if (p.command_timeout_ns < 0) throw ConfigError(who + ": command timeout must be >= 0 ns (0 disables it)");
  const auto ok = [](double g) { return std::isfinite(g) && g >= 0.0; };
  if (!ok(p.position_gain_per_s) || !ok(p.kv_nm_s_per_rad) || !ok(p.velocity_integral_time_s)) {
    throw ConfigError(who + ": position gain, velocity gain kv and integral time must be finite and >= 0");
  }
}

SimulatedCia402Drive::SimulatedCia402Drive(const SimulatedCia402DriveParams& params, const DcMotorParams& motor,
                                           double position_rad)
    : params_(params), plant_(motor, position_rad) {
  validate(params_);
  build_dictionary();
  update_scaling();
  update_actuals();
}

// ---- frames out ----------------------------------------------------------------------------------

void SimulatedCia402Drive::emit(const can::Frame& frame) noexcept {
  if (outbox_len_ < outbox_.size()) {
    outbox_[outbox_len_++] = frame;
  } else {
    ++counters_.tx_dropped;
  }
}

std::size_t SimulatedCia402Drive::flush(std::span<can::Frame> out) noexcept {
  const std::size_t n = std::min(outbox_len_, out.size());
  std::copy_n(outbox_.begin(), n, out.begin());
  counters_.tx_dropped += outbox_len_ - n;
  counters_.tx_frames += n;
  outbox_len_ = 0;
  return n;
}

void SimulatedCia402Drive::send_emcy(std::uint16_t code) noexcept {
  co::Emcy e;
  e.node = params_.node_id;
  e.error_code = code;
  e.error_register = static_cast<std::uint8_t>(get(kErrorRegister));
  can::Frame f;
  co::encode_emcy(e, f);
  emit(f);
  ++counters_.emcys;
}

// ---- frames in -----------------------------------------------------------------------------------

SimHandleResult SimulatedCia402Drive::handle(const can::Frame& frame, std::int64_t now_ns,
                                             std::span<can::Frame> out) noexcept {
  now_ns_ = now_ns;
  if (frame.extended || frame.rtr || frame.fd) return {};
  bool mine = false;
  const std::uint8_t node = params_.node_id;
  if (frame.id == co::kNmtId) {
    const auto m = co::decode_nmt(frame);
    if (m && (m->node == 0 || m->node == node)) {
      mine = true;
      handle_nmt(*m);
    }
  } else if (co::is_sync(frame)) {
    mine = true;
    if (nmt_ == co::NmtState::kOperational) handle_sync();
  } else if (frame.id == co::kSdoRequestBase + node) {
    mine = true;
    if (nmt_ != co::NmtState::kStopped) handle_sdo(frame);
  } else if (frame.id > co::kHeartbeatBase && frame.id <= co::kHeartbeatBase + co::kMaxNodeId) {
    mine = handle_heartbeat(frame);
  } else {
    mine = handle_rpdo(frame);
  }
  if (mine) ++counters_.rx_frames;
  return {mine, flush(out)};
}

// ---- step and counters ---------------------------------------------------------------------------

std::size_t SimulatedCia402Drive::step(double dt_s, std::int64_t now_ns, std::span<can::Frame> out) noexcept {
  now_ns_ = now_ns;
  if (!booted_) boot_up();
  const std::uint32_t period_ms = get(kHeartbeatTime);
  if (period_ms > 0 && now_ns >= next_heartbeat_ns_) {
    can::Frame f;
    co::encode_heartbeat(params_.node_id, nmt_, f);
    emit(f);
    ++counters_.heartbeats;
    next_heartbeat_ns_ = std::max(next_heartbeat_ns_ + std::int64_t{period_ms} * 1'000'000, now_ns);
  }
  if (booted_) check_consumers();
  if (state_ == State::kFaultReactionActive) enter(State::kFault);  // the reaction is: torque off
  if (state_ == State::kQuickStopActive) quick_stop_step(dt_s);
  if (state_ == State::kOperationEnabled && params_.command_timeout_ns > 0) {
    since_rpdo_s_ += dt_s;
    if (since_rpdo_s_ * 1e9 > static_cast<double>(params_.command_timeout_ns)) {
      timed_out_ = true;
      ++counters_.timeouts;
      raise_fault(kEmcyRpdoTimeout, kRegisterCommunication);
    }
  }
  plant_.step(control_torque(dt_s), dt_s);
  update_actuals();
  if (nmt_ == co::NmtState::kOperational) {
    for (std::size_t i = 0; i < kPdos; ++i) {
      const auto comm = static_cast<std::uint16_t>(kTpdoComm + i);
      const std::uint32_t timer_ms = get(comm, 5);
      if (!pdo_valid(comm) || is_sync_type(get(comm, 2)) || timer_ms == 0) continue;
      tpdo_[i].event_elapsed_s += dt_s;
      if (tpdo_[i].event_elapsed_s * 1000.0 >= static_cast<double>(timer_ms)) {
        tpdo_[i].event_elapsed_s = 0.0;
        send_tpdo(i);
      }
    }
  }
  return flush(out);
}

std::string SimulatedCia402Drive::counters_json() const {
  const auto& c = counters_;
  std::string s = "{";
  append_counter(s, "rx_frames", c.rx_frames, true);
  append_counter(s, "tx_frames", c.tx_frames);
  append_counter(s, "tx_dropped", c.tx_dropped);
  append_counter(s, "malformed", c.malformed);
  append_counter(s, "nmt", c.nmt);
  append_counter(s, "sdo_requests", c.sdo_requests);
  append_counter(s, "sdo_aborts", c.sdo_aborts);
  append_counter(s, "syncs", c.syncs);
  append_counter(s, "rpdos", c.rpdos);
  append_counter(s, "tpdos", c.tpdos);
  append_counter(s, "heartbeats", c.heartbeats);
  append_counter(s, "emcys", c.emcys);
  append_counter(s, "faults", c.faults);
  append_counter(s, "timeouts", c.timeouts);
  append_counter(s, "consumed_heartbeats", c.consumed_heartbeats);
  s += ",\"state\":\"";
  s += c402::state_name(state_);
  s += "\",\"nmt\":\"";
  s += co::nmt_state_name(nmt_);
  s += "\"}";
  return s;
}

}  // namespace servoloop::sim
