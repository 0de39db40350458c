#include "servoloop/drivers/cia402_drive.hpp"

#include <array>
#include <numbers>
#include <cmath>
#include <cstdio>
#include <string>

#include "servoloop/core/error.hpp"

namespace servoloop::drivers {

namespace od = cia402::od;
using canopen::PdoConfig;
using canopen::PdoMapEntry;
using canopen::PdoMapping;

namespace {

PdoConfig make_pdo(std::uint8_t number, std::initializer_list<PdoMapEntry> entries) {
  PdoConfig p;
  p.number = number;
  for (const auto& e : entries) p.mapping.add(e);
  return p;
}

PdoMapEntry target_entry(cia402::Mode mode) {
  switch (mode) {
    case cia402::Mode::kCyclicSyncVelocity: return {od::kTargetVelocity, 0, 32};
    case cia402::Mode::kCyclicSyncTorque: return {od::kTargetTorque, 0, 16};
    case cia402::Mode::kCyclicSyncPosition: break;
  }
  return {od::kTargetPosition, 0, 32};
}

bool maps(const std::vector<PdoConfig>& pdos, std::uint16_t index) {
  for (const auto& p : pdos) {
    if (p.mapping.find(index) >= 0) return true;
  }
  return false;
}

void check_pdos(const std::vector<PdoConfig>& pdos, std::uint8_t node, bool receive) {
  const std::string who = "cia402 drive " + std::to_string(node) + (receive ? " rpdos" : " tpdos");
  if (pdos.empty() || pdos.size() > canopen::kMaxPdos) {
    throw ConfigError(who + ": " + std::to_string(pdos.size()) + " PDOs (accepted: 1..4)");
  }
  for (std::size_t i = 0; i < pdos.size(); ++i) {
    canopen::validate(pdos[i], node, receive);
    for (std::size_t k = 0; k < i; ++k) {
      if (pdos[k].number == pdos[i].number) {
        throw ConfigError(who + ": PDO number " + std::to_string(pdos[i].number) + " given twice");
      }
    }
  }
}

void require(const std::vector<PdoConfig>& pdos, std::uint16_t index, std::uint8_t node, const char* what) {
  if (!maps(pdos, index)) {
    char hex[8];
    std::snprintf(hex, sizeof hex, "%04Xh", index);
    throw ConfigError("cia402 drive " + std::to_string(node) + ": " + what + " must map " + hex);
  }
}

bool finite(double x) noexcept { return std::isfinite(x); }

std::string hex32(std::uint32_t v) {
  char b[12];
  std::snprintf(b, sizeof b, "0x%08X", v);
  return b;
}

}  // namespace

std::string_view abort_option_name(std::int16_t code) noexcept {
  switch (code) {
    case abort_option::kNoAction: return "no action";
    case abort_option::kFault: return "fault";
    case abort_option::kDisableVoltage: return "disable voltage";
    case abort_option::kQuickStop: return "quick stop";
    default: return "manufacturer-specific";
  }
}

std::vector<PdoConfig> default_rpdos(cia402::Mode mode) {
  return {make_pdo(1, {{od::kControlword, 0, 16}, target_entry(mode)})};
}

std::vector<PdoConfig> feedforward_rpdos(cia402::Mode mode) {
  std::vector<PdoConfig> pdos = default_rpdos(mode);
  if (mode == cia402::Mode::kCyclicSyncPosition) {
    pdos.push_back(make_pdo(2, {{od::kVelocityOffset, 0, 32}, {od::kTorqueOffset, 0, 16}}));
  } else if (mode == cia402::Mode::kCyclicSyncVelocity) {
    pdos.push_back(make_pdo(2, {{od::kTorqueOffset, 0, 16}}));
  }
  return pdos;
}

std::vector<PdoConfig> default_tpdos() {
  return {make_pdo(1, {{od::kStatusword, 0, 16}, {od::kPositionActual, 0, 32}}),
          make_pdo(2, {{od::kVelocityActual, 0, 32}, {od::kTorqueActual, 0, 16}})};
}

Cia402Drive::Cia402Drive(const Cia402DriveParams& params) : params_(params) {
  const auto node = params_.node_id;
  if (!canopen::is_valid_node_id(node)) {
    throw ConfigError("cia402 drive: node id " + std::to_string(node) + " is out of range (accepted: 1..127)");
  }
  if (!params_.scaling.is_valid()) {
    throw ConfigError("cia402 drive " + std::to_string(node) +
                      ": scaling needs increments_per_rev, gear_ratio and rated_torque_nm finite and > 0");
  }
  if (params_.heartbeat_timeout_ns < 0) {
    throw ConfigError("cia402 drive " + std::to_string(node) + ": heartbeat timeout must be >= 0 ns");
  }
  if (!canopen::is_valid_node_id(params_.master_node_id) || params_.master_node_id == node) {
    throw ConfigError("cia402 drive " + std::to_string(node) + ": master heartbeat node id " +
                      std::to_string(params_.master_node_id) +
                      " (accepted: 1..127 and not the drive's own node id, whose heartbeat the drive produces)");
  }
  if (params_.abort_connection_option < abort_option::kNoAction ||
      params_.abort_connection_option > abort_option::kQuickStop) {
    throw ConfigError("cia402 drive " + std::to_string(node) + ": abort connection option (6007h) " +
                      std::to_string(params_.abort_connection_option) +
                      " (accepted: 0 no action, 1 fault, 2 disable voltage, 3 quick stop)");
  }
  if (params_.rpdos.empty()) params_.rpdos = default_rpdos(params_.mode);
  if (params_.tpdos.empty()) params_.tpdos = default_tpdos();
  check_pdos(params_.rpdos, node, true);
  check_pdos(params_.tpdos, node, false);
  require(params_.rpdos, od::kControlword, node, "rpdos");
  require(params_.rpdos, target_entry(params_.mode).index, node, "rpdos (for the mode's target)");
  require(params_.tpdos, od::kStatusword, node, "tpdos");
  require(params_.tpdos, od::kPositionActual, node, "tpdos");
  heartbeat_timeout_ns_ = params_.heartbeat_timeout_ns > 0 ? params_.heartbeat_timeout_ns
                                                            : 3 * std::int64_t{params_.heartbeat_ms} * 1'000'000;
}

void Cia402Drive::update_error_code() noexcept {
  const bool fault = drive_state_ == cia402::State::kFault || drive_state_ == cia402::State::kFaultReactionActive;
  state_.error_code = static_cast<std::uint8_t>(emcy_register_ | (fault ? 0x01 : 0x00));
}

void Cia402Drive::apply(std::uint16_t index, std::uint32_t raw, std::uint8_t bits) noexcept {
  const std::int32_t v = canopen::sign_extend(raw, bits);
  const auto& s = params_.scaling;
  switch (index) {
    case od::kStatusword:
      // TPDOs flow only while the node is Operational: this one speaks for the running node.
      left_operational_ = false;
      statusword_ = static_cast<std::uint16_t>(raw);
      drive_state_ = cia402::decode_state(statusword_);
      if (!drive_state_) ++counters_.undefined_states;
      break;
    case od::kPositionActual:
      position_actual_ = v;
      state_.position_rad = s.position_from_drive(v);
      break;
    case od::kVelocityActual: state_.velocity_rad_s = s.velocity_from_drive(v); break;
    case od::kTorqueActual: state_.torque_nm = s.torque_from_drive(static_cast<std::int16_t>(v)); break;
    default: break;
  }
}

FrameResult Cia402Drive::handle_tpdo(std::size_t i, const can::Frame& frame) noexcept {
  const PdoMapping& m = params_.tpdos[i].mapping;
  std::array<std::uint32_t, canopen::kMaxPdoEntries> values{};
  if (frame.len != m.bytes() || !canopen::unpack_pdo(m, frame.payload(), values)) {
    ++counters_.malformed;
    return FrameResult::kMalformed;
  }
  for (std::size_t k = 0; k < m.count; ++k) apply(m.entries[k].index, values[k], m.entries[k].bits);
  update_error_code();
  state_.stamp_ns = frame.timestamp_ns;
  ++counters_.tpdos;
  return FrameResult::kFeedback;
}

FrameResult Cia402Drive::handle(const can::Frame& frame) noexcept {
  if (frame.extended || frame.rtr || frame.fd) return FrameResult::kNotMine;
  const std::uint8_t node = params_.node_id;
  for (std::size_t i = 0; i < params_.tpdos.size(); ++i) {
    if (frame.id == canopen::tpdo_cob_id(params_.tpdos[i].number, node)) return handle_tpdo(i, frame);
  }
  // Only our master sends these: seen on our bus they come from another sender (a bus does not
  // hand a socket its own frames back).
  for (const auto& pdo : params_.rpdos) {
    if (frame.id == canopen::rpdo_cob_id(pdo.number, node)) {
      ++counters_.foreign;
      return FrameResult::kForeign;
    }
  }
  if (frame.id == canopen::kNmtId) {
    const auto nmt = canopen::decode_nmt(frame);
    if (nmt && (nmt->node == 0 || nmt->node == node)) {
      ++counters_.foreign;
      return FrameResult::kForeign;
    }
    return FrameResult::kNotMine;
  }
  if (frame.id == canopen::kHeartbeatBase + node) {
    const auto hb = canopen::decode_heartbeat(frame);
    if (!hb) {
      ++counters_.malformed;
      return FrameResult::kMalformed;
    }
    ++counters_.heartbeats;
    if (hb->state == canopen::NmtState::kBootUp) {
      // The node restarted: whatever its state machine showed before no longer holds.
      ++counters_.boot_ups;
      drive_state_.reset();
      update_error_code();
    }
    if (hb->state == canopen::NmtState::kOperational) {
      was_operational_ = true;
    } else if (was_operational_) {
      left_operational_ = true;  // rebooted or stopped: its power stage is off until it says otherwise
    }
    nmt_state_ = hb->state;
    last_heartbeat_ns_ = frame.timestamp_ns;
    return FrameResult::kFeedback;
  }
  if (frame.id == canopen::kEmcyBase + node) {
    const auto e = canopen::decode_emcy(frame);
    if (!e) {
      ++counters_.malformed;
      return FrameResult::kMalformed;
    }
    ++counters_.emcys;
    last_emcy_ = *e;
    emcy_register_ = e->error_code == 0 ? std::uint8_t{0} : e->error_register;
    update_error_code();
    return FrameResult::kFeedback;
  }
  return FrameResult::kNotMine;
}

bool Cia402Drive::heartbeat_expired(std::int64_t now_ns) const noexcept {
  return heartbeat_timeout_ns_ > 0 && last_heartbeat_ns_ >= 0 && now_ns - last_heartbeat_ns_ > heartbeat_timeout_ns_;
}

PowerState Cia402Drive::power_state() const noexcept {
  if (left_operational_) return PowerState::kDisabled;
  if (!drive_state_) return PowerState::kUnknown;
  switch (*drive_state_) {
    case cia402::State::kOperationEnabled: return PowerState::kEnabled;
    case cia402::State::kFault:
    case cia402::State::kFaultReactionActive: return PowerState::kFault;
    default: return PowerState::kDisabled;
  }
}

CommandMode Cia402Drive::command_mode() const noexcept {
  switch (params_.mode) {
    case cia402::Mode::kCyclicSyncPosition: return CommandMode::kPosition;
    case cia402::Mode::kCyclicSyncVelocity: return CommandMode::kVelocity;
    case cia402::Mode::kCyclicSyncTorque: break;
  }
  return CommandMode::kTorque;
}

Cia402Drive::Targets Cia402Drive::hold_targets() const noexcept {
  Targets t;
  t.position = position_actual_;
  return t;
}

std::size_t Cia402Drive::write_rpdos(std::uint16_t controlword, const Targets& t, std::span<can::Frame> out) noexcept {
  if (out.size() < params_.rpdos.size()) return 0;  // a partial set would split controlword and target
  controlword_ = controlword;
  for (std::size_t i = 0; i < params_.rpdos.size(); ++i) {
    const auto& pdo = params_.rpdos[i];
    std::array<std::uint32_t, canopen::kMaxPdoEntries> values{};
    for (std::size_t k = 0; k < pdo.mapping.count; ++k) {
      switch (pdo.mapping.entries[k].index) {
        case od::kControlword: values[k] = controlword; break;
        case od::kTargetPosition: values[k] = static_cast<std::uint32_t>(t.position); break;
        case od::kTargetVelocity: values[k] = static_cast<std::uint32_t>(t.velocity); break;
        case od::kTargetTorque: values[k] = static_cast<std::uint16_t>(t.torque); break;
        case od::kVelocityOffset: values[k] = static_cast<std::uint32_t>(t.velocity_offset); break;
        case od::kTorqueOffset: values[k] = static_cast<std::uint16_t>(t.torque_offset); break;
        case od::kModesOfOperation: values[k] = static_cast<std::uint8_t>(params_.mode); break;
        default: break;  // objects we do not drive are sent as 0
      }
    }
    can::Frame& f = out[i];
    f = can::Frame{};
    f.id = canopen::rpdo_cob_id(pdo.number, params_.node_id);
    f.len = static_cast<std::uint8_t>(canopen::pack_pdo(
        pdo.mapping, std::span<const std::uint32_t>(values.data(), pdo.mapping.count),
        std::span<std::uint8_t, can::kMaxClassicData>(f.data.data(), can::kMaxClassicData)));
    ++counters_.rpdos;
  }
  return params_.rpdos.size();
}

std::size_t Cia402Drive::encode_enable(std::span<can::Frame> out) noexcept {
  const auto st = drive_state_.value_or(cia402::State::kSwitchOnDisabled);
  return write_rpdos(cia402::controlword_toward_enabled(st, controlword_, true), hold_targets(), out);
}

std::size_t Cia402Drive::encode_disable(std::span<can::Frame> out) noexcept {
  const auto st = drive_state_.value_or(cia402::State::kSwitchOnDisabled);
  return write_rpdos(cia402::controlword_toward_disabled(st), hold_targets(), out);
}

std::size_t Cia402Drive::encode_quick_stop(std::span<can::Frame> out) noexcept {
  return write_rpdos(cia402::cw::kQuickStop, hold_targets(), out);
}

std::size_t Cia402Drive::encode_command(const JointCommand& cmd, std::span<can::Frame> out) noexcept {
  const auto st = drive_state_.value_or(cia402::State::kSwitchOnDisabled);
  const std::uint16_t controlword = cia402::controlword_toward_enabled(st, controlword_, false);
  Targets t = hold_targets();
  if (!ready()) return write_rpdos(controlword, t, out);
  const auto& s = params_.scaling;
  switch (params_.mode) {
    case cia402::Mode::kCyclicSyncPosition:
      if (!finite(cmd.position_rad) || !finite(cmd.velocity_rad_s) || !finite(cmd.torque_nm)) break;
      t.position = s.position_to_drive(cmd.position_rad);
      t.velocity_offset = s.velocity_to_drive(cmd.velocity_rad_s);
      t.torque_offset = s.torque_to_drive(cmd.torque_nm);
      return write_rpdos(controlword, t, out);
    case cia402::Mode::kCyclicSyncVelocity:
      if (!finite(cmd.velocity_rad_s) || !finite(cmd.torque_nm)) break;
      t.velocity = s.velocity_to_drive(cmd.velocity_rad_s);
      t.torque_offset = s.torque_to_drive(cmd.torque_nm);
      return write_rpdos(controlword, t, out);
    case cia402::Mode::kCyclicSyncTorque:
      if (!finite(cmd.torque_nm)) break;
      t.torque = s.torque_to_drive(cmd.torque_nm);
      return write_rpdos(controlword, t, out);
  }
  ++counters_.non_finite_commands;
  return write_rpdos(controlword, t, out);
}

// ---- setup ---------------------------------------------------------------------------------------

cia402::Scaling read_scaling(canopen::SdoClient& sdo, cia402::VelocityUnit unit) {
  const auto ratio = [&](std::uint16_t index, const char* what) {
    const auto num = sdo.read<std::uint32_t>(index, 1);
    const auto den = sdo.read<std::uint32_t>(index, 2);
    if (num == 0 || den == 0) {
      throw ProtocolError("canopen node " + std::to_string(sdo.node_id()) + ": " + what + " " +
                          canopen::object_name(index, 1) + "/" + canopen::object_name(index, 2) + " is " +
                          std::to_string(num) + "/" + std::to_string(den) + " (both must be > 0)");
    }
    return static_cast<double>(num) / static_cast<double>(den);
  };
  cia402::Scaling s;
  s.increments_per_rev = ratio(od::kEncoderResolution, "encoder resolution");
  s.gear_ratio = ratio(od::kGearRatio, "gear ratio");
  const auto rated_mnm = sdo.read<std::uint32_t>(od::kRatedTorque, 0);
  if (rated_mnm == 0) {
    throw ProtocolError("canopen node " + std::to_string(sdo.node_id()) + ": rated torque 6076h:00 is 0 mN m");
  }
  s.rated_torque_nm = static_cast<double>(rated_mnm) / 1000.0;
  s.velocity_unit = unit;
  return s;
}

// The drive's own stop when the master dies (SIGKILL, power loss): CiA 301 consumer heartbeat
// 1016h plus CiA 402 abort connection option 6007h. How a consumer behaves, as CANopenNode
// implements it (301/CO_HBconsumer.c, CO_HBconsumer_initEntry / CO_HBconsumer_process): an entry
// with node id 0 or time 0 is unused; a used one waits until the producer's first heartbeat
// (boot-up does not count) and only then times out; on timeout it raises EMCY 0x8130 with the
// communication bit of 1001h; a boot-up from a monitored producer signals a remote reset and
// waits for a heartbeat again; monitoring runs only in Pre-operational and Operational. So the
// master's heartbeat must run from the first cycle on (the control loop produces it), and the
// drive is not protected before that first heartbeat.
WatchdogCheck configure_connection_monitoring(canopen::SdoClient& sdo, const Cia402Drive& drive) {
  const auto& p = drive.params();
  if (p.consumer_timeout_ms == 0) {
    return {false, "consumer heartbeat 1016h not configured (consumer timeout 0 ms)"};
  }
  const std::uint32_t entry = canopen::encode_consumer_heartbeat(p.master_node_id, p.consumer_timeout_ms);
  const std::string entry_text = hex32(entry) + " (node " + std::to_string(p.master_node_id) + ", " +
                                 std::to_string(p.consumer_timeout_ms) + " ms)";
  const std::string option_text =
      std::to_string(p.abort_connection_option) + " (" + std::string(abort_option_name(p.abort_connection_option)) + ")";
  try {
    // Sub 0 is the number of entries; a drive with 1016h has at least one.
    sdo.write<std::uint32_t>(canopen::kConsumerHeartbeatIndex, 1, entry);
    const auto entry_back = sdo.read<std::uint32_t>(canopen::kConsumerHeartbeatIndex, 1);
    if (entry_back != entry) {
      return {false, "1016h:01 reads " + hex32(entry_back) + " after writing " + entry_text};
    }
    sdo.write<std::int16_t>(od::kAbortConnectionOption, 0, p.abort_connection_option);
    const auto option_back = sdo.read<std::int16_t>(od::kAbortConnectionOption, 0);
    if (option_back != p.abort_connection_option) {
      return {false, "6007h reads " + std::to_string(option_back) + " after writing " + option_text +
                         "; 1016h:01 = " + entry_text};
    }
  } catch (const canopen::SdoAbortError& e) {
    // The drive has no heartbeat consumer (or refuses the value): it cannot stop on its own.
    return {false, canopen::object_name(e.index(), e.subindex()) + " aborted with " + hex32(e.abort_code()) + " (" +
                       std::string(canopen::sdo_abort_text(e.abort_code())) + ")"};
  }
  return {true, "1016h:01 = " + entry_text + ", 6007h = " + option_text + ", read back"};
}

WatchdogCheck setup_cia402_node(can::Bus& bus, canopen::SdoClient& sdo, const Cia402Drive& drive) {
  const auto& p = drive.params();
  if (sdo.node_id() != p.node_id) {
    throw ConfigError("setup_cia402_node: SDO client talks to node " + std::to_string(sdo.node_id()) +
                      ", the drive is node " + std::to_string(p.node_id));
  }
  // PDO mapping can only change outside Operational.
  canopen::send_nmt(bus, canopen::NmtCommand::kEnterPreOperational, p.node_id);
  sdo.write<std::uint16_t>(0x1017, 0, p.heartbeat_ms);
  WatchdogCheck check = configure_connection_monitoring(sdo, drive);
  for (const auto& pdo : p.rpdos) canopen::configure_pdo(sdo, pdo, true);
  for (const auto& pdo : p.tpdos) canopen::configure_pdo(sdo, pdo, false);
  const auto mode = static_cast<std::int8_t>(p.mode);
  sdo.write<std::int8_t>(od::kModesOfOperation, 0, mode);
  const auto shown = sdo.read<std::int8_t>(od::kModesDisplay, 0);
  if (shown != mode) {
    throw ProtocolError("canopen node " + std::to_string(p.node_id) + ": modes of operation display 6061h:00 shows " +
                        std::to_string(shown) + " after writing " + std::to_string(mode) + " (" +
                        std::string(cia402::mode_name(p.mode)) + ") to 6060h:00");
  }
  canopen::send_nmt(bus, canopen::NmtCommand::kStart, p.node_id);
  return check;
}

double Cia402Drive::position_resolution_rad() const noexcept {
  return 2.0 * std::numbers::pi / params_.scaling.increments_per_rev / params_.scaling.gear_ratio;
}

// Its RPDOs every cycle, its synchronous TPDOs every n-th SYNC (an event-driven one once per
// cycle, as fast as its values change), and its heartbeat at heartbeat_ms. The bus's SYNC and
// the daemon's own heartbeat belong to the bus (the daemon adds them).
std::vector<can::PlannedFrame> Cia402Drive::planned_frames() const {
  std::vector<can::PlannedFrame> out;
  for (const canopen::PdoConfig& p : params_.rpdos) {
    out.push_back({"RPDO" + std::to_string(p.number), {.len = static_cast<std::uint8_t>(p.mapping.bytes())}, 1.0, 0.0});
  }
  for (const canopen::PdoConfig& p : params_.tpdos) {
    const bool synchronous = p.transmission_type >= 1 && p.transmission_type <= 240;
    out.push_back({"TPDO" + std::to_string(p.number), {.len = static_cast<std::uint8_t>(p.mapping.bytes())},
                   synchronous ? 1.0 / p.transmission_type : 1.0, 0.0});
  }
  if (params_.heartbeat_ms > 0) out.push_back({"heartbeat", {.len = 1}, 0.0, 1000.0 / params_.heartbeat_ms});
  return out;
}

}  // namespace servoloop::drivers
