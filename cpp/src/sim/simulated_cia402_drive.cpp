#include "servoloop/sim/simulated_cia402_drive.hpp"

#include <algorithm>
#include <cmath>
#include <string>

#include "json_fields.hpp"
#include "servoloop/core/error.hpp"

namespace servoloop::sim {

namespace co = drivers::canopen;
namespace c402 = drivers::cia402;
namespace od = drivers::cia402::od;
using c402::State;

namespace {

constexpr std::uint16_t kDeviceType = 0x1000;
constexpr std::uint16_t kErrorRegister = 0x1001;
constexpr std::uint16_t kDeviceNameIndex = 0x1008;
constexpr std::uint16_t kSoftwareVersionIndex = 0x100A;
constexpr std::uint16_t kHeartbeatTime = 0x1017;
constexpr std::uint16_t kIdentity = 0x1018;
constexpr std::uint16_t kRpdoComm = 0x1400;
constexpr std::uint16_t kRpdoMap = 0x1600;
constexpr std::uint16_t kTpdoComm = 0x1800;
constexpr std::uint16_t kTpdoMap = 0x1A00;

constexpr std::uint8_t kRegisterGeneric = 0x01;
constexpr std::uint8_t kRegisterCommunication = 0x10;
constexpr std::uint8_t kRegisterProfile = 0x20;
constexpr std::uint8_t kRegisterManufacturer = 0x80;

constexpr std::uint32_t kFollowingErrorOff = 0xFFFFFFFFU;

std::uint32_t mask_of(std::uint8_t bits) noexcept {
  return bits >= 32 ? 0xFFFFFFFFU : ((std::uint32_t{1} << bits) - 1U);
}

bool in_range(std::uint16_t index, std::uint16_t base) noexcept { return index >= base && index < base + 4; }

bool is_sync_type(std::uint32_t t) noexcept { return t <= 240; }

}  // namespace

void validate(const SimulatedCia402DriveParams& p) {
  const std::string who = "simulated cia402 drive " + std::to_string(p.node_id);
  if (!co::is_valid_node_id(p.node_id)) throw ConfigError(who + ": node id out of range (accepted: 1..127)");
  if (p.encoder_increments == 0 || p.gear_motor_revs == 0 || p.gear_shaft_revs == 0 || p.rated_torque_mnm == 0) {
    throw ConfigError(who + ": encoder increments, gear revolutions and rated torque must be > 0");
  }
  if (p.max_torque_per_mille > 32767) {
    throw ConfigError(who + ": max torque must be <= 32767 per mille (it is compared with INTEGER16 torques)");
  }
  if (p.command_timeout_ns < 0) throw ConfigError(who + ": command timeout must be >= 0 ns (0 disables it)");
  const auto ok = [](double g) { return std::isfinite(g) && g >= 0.0; };
  if (!ok(p.kp_nm_per_rad) || !ok(p.kd_nm_s_per_rad) || !ok(p.kv_nm_s_per_rad)) {
    throw ConfigError(who + ": gains kp, kd, kv must be finite and >= 0");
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

// ---- the object dictionary -----------------------------------------------------------------------

void SimulatedCia402Drive::add(std::uint16_t index, std::uint8_t sub, std::uint8_t bits, Access access,
                               std::uint32_t value, bool mappable) {
  od_.push_back(Entry{index, sub, bits, access, mappable, value & mask_of(bits), value & mask_of(bits)});
}

void SimulatedCia402Drive::build_dictionary() {
  const auto& p = params_;
  const std::uint8_t node = p.node_id;
  const auto ro = Access::kRo;
  const auto rw = Access::kRw;
  const auto cst = Access::kConst;
  add(kDeviceType, 0, 32, cst, c402::kDeviceTypeServo);
  add(kErrorRegister, 0, 8, ro, 0);
  add(kDeviceNameIndex, 0, 0, cst, 0);
  add(kSoftwareVersionIndex, 0, 0, cst, 0);
  add(kHeartbeatTime, 0, 16, rw, p.heartbeat_ms);
  add(kIdentity, 0, 8, cst, 4);
  add(kIdentity, 1, 32, ro, 0x00000000);  // vendor id: none registered
  add(kIdentity, 2, 32, ro, 0x00000402);  // product code
  add(kIdentity, 3, 32, ro, 0x00010000);  // revision 1.0
  add(kIdentity, 4, 32, ro, node);        // serial number
  // PDOs: RPDO1 = controlword + target position, TPDO1 = statusword + position actual, TPDO2 =
  // velocity actual + torque actual; the others exist but are invalid and unmapped.
  for (std::uint8_t i = 0; i < kPdos; ++i) {
    const bool on = i == 0;
    const auto rcob = co::rpdo_cob_id(i + 1U, node) | (on ? 0 : co::kCobIdInvalid);
    add(static_cast<std::uint16_t>(kRpdoComm + i), 0, 8, cst, 2);
    add(static_cast<std::uint16_t>(kRpdoComm + i), 1, 32, rw, rcob);
    add(static_cast<std::uint16_t>(kRpdoComm + i), 2, 8, rw, 255);
    const std::uint16_t rmap = static_cast<std::uint16_t>(kRpdoMap + i);
    add(rmap, 0, 8, rw, on ? 2 : 0);
    for (std::uint8_t k = 1; k <= co::kMaxPdoEntries; ++k) {
      std::uint32_t v = 0;
      if (on && k == 1) v = co::encode_map_entry({od::kControlword, 0, 16});
      if (on && k == 2) v = co::encode_map_entry({od::kTargetPosition, 0, 32});
      add(rmap, k, 32, rw, v);
    }
    const bool ton = i < 2;
    const auto tcob = co::tpdo_cob_id(i + 1U, node) | (ton ? 0 : co::kCobIdInvalid);
    const std::uint16_t tcomm = static_cast<std::uint16_t>(kTpdoComm + i);
    add(tcomm, 0, 8, cst, 6);
    add(tcomm, 1, 32, rw, tcob);
    add(tcomm, 2, 8, rw, 1);
    add(tcomm, 3, 16, rw, 0);  // inhibit time [100 us]
    add(tcomm, 5, 16, rw, 0);  // event timer [ms]
    add(tcomm, 6, 8, rw, 0);   // SYNC start value
    const std::uint16_t tmap = static_cast<std::uint16_t>(kTpdoMap + i);
    add(tmap, 0, 8, rw, ton ? 2 : 0);
    for (std::uint8_t k = 1; k <= co::kMaxPdoEntries; ++k) {
      std::uint32_t v = 0;
      if (i == 0 && k == 1) v = co::encode_map_entry({od::kStatusword, 0, 16});
      if (i == 0 && k == 2) v = co::encode_map_entry({od::kPositionActual, 0, 32});
      if (i == 1 && k == 1) v = co::encode_map_entry({od::kVelocityActual, 0, 32});
      if (i == 1 && k == 2) v = co::encode_map_entry({od::kTorqueActual, 0, 16});
      add(tmap, k, 32, rw, v);
    }
  }
  add(kCia402InjectFaultIndex, 0, 16, rw, 0);
  add(kCia402UserLabelIndex, 0, 0, rw, 0);
  add(od::kErrorCode, 0, 16, ro, 0, true);
  add(od::kControlword, 0, 16, rw, 0, true);
  add(od::kStatusword, 0, 16, ro, 0, true);
  add(od::kModesOfOperation, 0, 8, rw, 8, true);
  add(od::kModesDisplay, 0, 8, ro, 8, true);
  add(od::kPositionActual, 0, 32, ro, 0, true);
  add(od::kFollowingErrorWindow, 0, 32, rw, p.following_error_window);
  add(od::kFollowingErrorTimeout, 0, 16, rw, p.following_error_timeout_ms);
  add(od::kVelocityActual, 0, 32, ro, 0, true);
  add(od::kTargetTorque, 0, 16, rw, 0, true);
  add(od::kMaxTorque, 0, 16, rw, p.max_torque_per_mille, true);
  add(od::kRatedTorque, 0, 32, rw, p.rated_torque_mnm);
  add(od::kTorqueActual, 0, 16, ro, 0, true);
  add(od::kTargetPosition, 0, 32, rw, 0, true);
  add(od::kEncoderResolution, 0, 8, cst, 2);
  add(od::kEncoderResolution, 1, 32, rw, p.encoder_increments);
  add(od::kEncoderResolution, 2, 32, rw, 1);
  add(od::kGearRatio, 0, 8, cst, 2);
  add(od::kGearRatio, 1, 32, rw, p.gear_motor_revs);
  add(od::kGearRatio, 2, 32, rw, p.gear_shaft_revs);
  add(od::kVelocityOffset, 0, 32, rw, 0, true);
  add(od::kTorqueOffset, 0, 16, rw, 0, true);
  add(od::kTargetVelocity, 0, 32, rw, 0, true);
  add(od::kSupportedModes, 0, 32, cst, (1U << 7) | (1U << 8) | (1U << 9));  // CSP, CSV, CST
  std::sort(od_.begin(), od_.end(), [](const Entry& a, const Entry& b) {
    return a.index != b.index ? a.index < b.index : a.subindex < b.subindex;
  });
  od_.shrink_to_fit();
}

const SimulatedCia402Drive::Entry* SimulatedCia402Drive::find(std::uint16_t index, std::uint8_t sub) const noexcept {
  const auto it = std::lower_bound(od_.begin(), od_.end(), std::pair{index, sub}, [](const Entry& e, const auto& k) {
    return e.index != k.first ? e.index < k.first : e.subindex < k.second;
  });
  return (it != od_.end() && it->index == index && it->subindex == sub) ? &*it : nullptr;
}

SimulatedCia402Drive::Entry* SimulatedCia402Drive::find(std::uint16_t index, std::uint8_t sub) noexcept {
  return const_cast<Entry*>(std::as_const(*this).find(index, sub));
}

bool SimulatedCia402Drive::index_exists(std::uint16_t index) const noexcept {
  return std::any_of(od_.begin(), od_.end(), [&](const Entry& e) { return e.index == index; });
}

std::uint32_t SimulatedCia402Drive::get(std::uint16_t index, std::uint8_t sub) const noexcept {
  const Entry* e = find(index, sub);
  return e ? e->value : 0;
}

void SimulatedCia402Drive::set(std::uint16_t index, std::uint8_t sub, std::uint32_t value) noexcept {
  if (Entry* e = find(index, sub)) e->value = value & mask_of(e->bits);
}

std::int32_t SimulatedCia402Drive::get_signed(std::uint16_t index) const noexcept {
  const Entry* e = find(index, 0);
  return e ? co::sign_extend(e->value, e->bits) : 0;
}

std::optional<std::uint32_t> SimulatedCia402Drive::object(std::uint16_t index, std::uint8_t sub) const noexcept {
  const Entry* e = find(index, sub);
  if (!e || e->bits == 0) return std::nullopt;
  return e->value;
}

std::span<const char> SimulatedCia402Drive::string_value(std::uint16_t index) const noexcept {
  switch (index) {
    case kDeviceNameIndex: return {kDeviceNameText.data(), kDeviceNameText.size()};
    case kSoftwareVersionIndex: return {kSoftwareVersionText.data(), kSoftwareVersionText.size()};
    case kCia402UserLabelIndex: return {label_.data(), label_len_};
    default: return {};
  }
}

bool SimulatedCia402Drive::write_string(std::uint16_t index, std::span<const std::uint8_t> data) noexcept {
  if (index != kCia402UserLabelIndex || data.size() > kLabelMax) return false;
  std::copy(data.begin(), data.end(), label_.begin());
  label_len_ = data.size();
  return true;
}

void SimulatedCia402Drive::reset_dictionary(bool communication_only) noexcept {
  for (Entry& e : od_) {
    if (!communication_only || (e.index >= 0x1000 && e.index <= 0x1FFF)) e.value = e.initial;
  }
  if (!communication_only) label_len_ = 0;
  rpdo_ = {};
  tpdo_ = {};
  transfer_ = {};
  update_scaling();
}

// ---- dictionary writes -----------------------------------------------------------------------------

bool SimulatedCia402Drive::pdo_valid(std::uint16_t comm_index) const noexcept {
  return (get(comm_index, 1) & co::kCobIdInvalid) == 0;
}

co::PdoMapping SimulatedCia402Drive::mapping(std::uint16_t map_index) const noexcept {
  co::PdoMapping m;
  const auto n = std::min<std::uint32_t>(get(map_index, 0), co::kMaxPdoEntries);
  for (std::uint8_t k = 1; k <= n; ++k) m.add(co::decode_map_entry(get(map_index, k)));
  return m;
}

std::uint32_t SimulatedCia402Drive::check_mapping(std::uint16_t map_index, std::uint8_t count) const noexcept {
  if (count > co::kMaxPdoEntries) return co::kAbortInvalidValue;
  const bool receive = in_range(map_index, kRpdoMap);
  std::size_t bits = 0;
  for (std::uint8_t k = 1; k <= count; ++k) {
    const co::PdoMapEntry m = co::decode_map_entry(get(map_index, k));
    const Entry* e = find(m.index, m.subindex);
    if (!e) return co::kAbortNoObject;
    // RPDOs write their objects, so they may map only writable ones.
    if (!e->mappable || e->bits != m.bits || (receive && e->access != Access::kRw)) return co::kAbortNotMappable;
    bits += m.bits;
  }
  return bits > 64 ? co::kAbortPdoLength : 0;
}

std::uint32_t SimulatedCia402Drive::check_write(const Entry& e, std::uint32_t value) const noexcept {
  if (e.access != Access::kRw) return co::kAbortReadOnly;
  const std::uint16_t i = e.index;
  if (i == od::kModesOfOperation && !c402::decode_mode(static_cast<std::int8_t>(value))) return co::kAbortInvalidValue;
  const bool comm = in_range(i, kRpdoComm) || in_range(i, kTpdoComm);
  const bool map = in_range(i, kRpdoMap) || in_range(i, kTpdoMap);
  if (comm && e.subindex == 1) {
    // Only 11-bit COB-IDs; a valid PDO must have a mapping that fits a classic frame.
    if ((value & 0x20000000U) != 0 || (value & 0x1FFFF800U) != 0) return co::kAbortInvalidValue;
  }
  if (comm && e.subindex == 2 && !(value <= 240 || value >= 254)) return co::kAbortInvalidValue;
  if (map) {
    const auto comm_index = static_cast<std::uint16_t>(i - (kRpdoMap - kRpdoComm));
    if (pdo_valid(comm_index)) return co::kAbortDeviceState;
    if (e.subindex == 0) return check_mapping(i, static_cast<std::uint8_t>(value));
    if (get(i, 0) != 0) return co::kAbortDeviceState;
  }
  return 0;
}

std::uint32_t SimulatedCia402Drive::write(Entry& e, std::uint32_t value) noexcept {
  value &= mask_of(e.bits);
  if (const std::uint32_t code = check_write(e, value)) return code;
  e.value = value;
  after_write(e);
  return 0;
}

void SimulatedCia402Drive::after_write(const Entry& e) noexcept {
  switch (e.index) {
    case od::kControlword: on_controlword(static_cast<std::uint16_t>(e.value)); break;
    case od::kModesOfOperation: set(od::kModesDisplay, 0, e.value); break;
    case kHeartbeatTime: next_heartbeat_ns_ = now_ns_ + std::int64_t{e.value} * 1'000'000; break;
    case kCia402InjectFaultIndex:
      if (e.value != 0) raise_fault(static_cast<std::uint16_t>(e.value), kRegisterManufacturer);
      break;
    case od::kEncoderResolution:
    case od::kGearRatio:
    case od::kRatedTorque: update_scaling(); break;
    default:
      if (in_range(e.index, kTpdoComm)) tpdo_[e.index - kTpdoComm] = {};
      break;
  }
}

void SimulatedCia402Drive::update_scaling() noexcept {
  const auto ratio = [&](std::uint16_t index) {
    const std::uint32_t den = get(index, 2);
    return den == 0 ? 0.0 : static_cast<double>(get(index, 1)) / static_cast<double>(den);
  };
  scaling_.increments_per_rev = ratio(od::kEncoderResolution);
  scaling_.gear_ratio = ratio(od::kGearRatio);
  scaling_.rated_torque_nm = static_cast<double>(get(od::kRatedTorque)) / 1000.0;
  scaling_.velocity_unit = c402::VelocityUnit::kIncrementsPerSecond;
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

// ---- NMT -----------------------------------------------------------------------------------------

void SimulatedCia402Drive::boot_up() noexcept {
  booted_ = true;
  nmt_ = co::NmtState::kPreOperational;
  can::Frame f;
  co::encode_heartbeat(params_.node_id, co::NmtState::kBootUp, f);
  emit(f);
  ++counters_.heartbeats;
  next_heartbeat_ns_ = now_ns_ + std::int64_t{get(kHeartbeatTime)} * 1'000'000;
  if (state_ == State::kNotReadyToSwitchOn) enter(State::kSwitchOnDisabled);
}

void SimulatedCia402Drive::handle_nmt(const co::NmtMessage& m) noexcept {
  ++counters_.nmt;
  switch (m.command) {
    case co::NmtCommand::kStart: nmt_ = co::NmtState::kOperational; break;
    case co::NmtCommand::kStop: nmt_ = co::NmtState::kStopped; break;
    case co::NmtCommand::kEnterPreOperational: nmt_ = co::NmtState::kPreOperational; break;
    case co::NmtCommand::kResetNode:
      reset_dictionary(false);
      last_controlword_ = 0;
      enter(State::kNotReadyToSwitchOn);
      boot_up();
      break;
    case co::NmtCommand::kResetCommunication:
      reset_dictionary(true);
      boot_up();
      break;
  }
}

// ---- SDO server ----------------------------------------------------------------------------------

void SimulatedCia402Drive::sdo_reply(const co::SdoMessage& m) noexcept {
  can::Frame f;
  f.id = co::kSdoResponseBase + params_.node_id;
  f.len = co::kSdoLength;
  co::encode_sdo(m, std::span<std::uint8_t, co::kSdoLength>(f.data.data(), co::kSdoLength));
  emit(f);
}

void SimulatedCia402Drive::sdo_abort(std::uint16_t index, std::uint8_t sub, std::uint32_t code) noexcept {
  transfer_.active = false;
  ++counters_.sdo_aborts;
  sdo_reply(co::sdo_abort(index, sub, code));
}

void SimulatedCia402Drive::sdo_initiate_upload(const co::SdoMessage& m) noexcept {
  transfer_.active = false;
  const Entry* e = find(m.index, m.subindex);
  if (!e) return sdo_abort(m.index, m.subindex, index_exists(m.index) ? co::kAbortNoSubindex : co::kAbortNoObject);
  co::SdoMessage r;
  r.kind = co::SdoKind::kInitiateUploadResponse;
  r.index = m.index;
  r.subindex = m.subindex;
  r.size_indicated = true;
  if (e->bits != 0) {
    r.expedited = true;
    r.data_len = static_cast<std::uint8_t>(e->bits / 8);
    for (std::size_t k = 0; k < r.data_len; ++k) r.data[k] = static_cast<std::uint8_t>(e->value >> (8 * k));
    return sdo_reply(r);
  }
  const auto text = string_value(m.index);
  if (text.size() <= co::kSdoExpeditedMax) {
    r.expedited = true;
    r.data_len = static_cast<std::uint8_t>(text.size());
    std::copy(text.begin(), text.end(), r.data.begin());
    return sdo_reply(r);
  }
  transfer_ = Transfer{};
  transfer_.active = true;
  transfer_.upload = true;
  transfer_.index = m.index;
  transfer_.subindex = m.subindex;
  transfer_.source = text;
  transfer_.size = text.size();
  r.size = static_cast<std::uint32_t>(transfer_.size);
  sdo_reply(r);
}

void SimulatedCia402Drive::sdo_upload_segment(const co::SdoMessage& m) noexcept {
  Transfer& t = transfer_;
  if (!t.active || !t.upload) return sdo_abort(t.index, t.subindex, co::kAbortCommandSpecifier);
  if (m.toggle != t.toggle) return sdo_abort(t.index, t.subindex, co::kAbortToggleBit);
  const std::size_t n = std::min(co::kSdoSegmentMax, t.size - t.offset);
  const bool last = t.offset + n == t.size;
  sdo_reply(co::sdo_segment(co::SdoKind::kUploadSegmentResponse, t.toggle, last,
                            std::span<const std::uint8_t>(reinterpret_cast<const std::uint8_t*>(t.source.data()) + t.offset, n)));
  t.offset += n;
  t.toggle = !t.toggle;
  if (last) t.active = false;
}

void SimulatedCia402Drive::sdo_initiate_download(const co::SdoMessage& m) noexcept {
  transfer_.active = false;
  Entry* e = find(m.index, m.subindex);
  if (!e) return sdo_abort(m.index, m.subindex, index_exists(m.index) ? co::kAbortNoSubindex : co::kAbortNoObject);
  if (e->access != Access::kRw) return sdo_abort(m.index, m.subindex, co::kAbortReadOnly);
  const std::size_t width = e->bits / 8U;
  const bool numeric = e->bits != 0;
  if (m.expedited) {
    if (numeric && m.size_indicated && m.data_len != width) return sdo_abort(m.index, m.subindex, co::kAbortTypeLength);
    if (numeric) {
      std::uint32_t v = 0;
      for (std::size_t k = 0; k < std::min<std::size_t>(m.data_len, 4); ++k) v |= std::uint32_t{m.data[k]} << (8 * k);
      if (const std::uint32_t code = write(*e, v)) return sdo_abort(m.index, m.subindex, code);
    } else if (!write_string(m.index, m.payload())) {
      return sdo_abort(m.index, m.subindex, co::kAbortTypeLength);
    }
  } else {
    const std::size_t size = m.size_indicated ? m.size : transfer_.buffer.size();
    if ((numeric && size != width) || size > transfer_.buffer.size()) {
      return sdo_abort(m.index, m.subindex, co::kAbortTypeLength);
    }
    transfer_ = Transfer{};
    transfer_.active = true;
    transfer_.index = m.index;
    transfer_.subindex = m.subindex;
    transfer_.size = size;
  }
  co::SdoMessage r;
  r.kind = co::SdoKind::kInitiateDownloadResponse;
  r.index = m.index;
  r.subindex = m.subindex;
  sdo_reply(r);
}

void SimulatedCia402Drive::sdo_download_segment(const co::SdoMessage& m) noexcept {
  Transfer& t = transfer_;
  if (!t.active || t.upload) return sdo_abort(t.index, t.subindex, co::kAbortCommandSpecifier);
  if (m.toggle != t.toggle) return sdo_abort(t.index, t.subindex, co::kAbortToggleBit);
  if (t.offset + m.data_len > t.size) return sdo_abort(t.index, t.subindex, co::kAbortTypeLength);
  std::copy_n(m.data.begin(), m.data_len, t.buffer.begin() + static_cast<std::ptrdiff_t>(t.offset));
  t.offset += m.data_len;
  if (m.last) {
    t.active = false;
    Entry* e = find(t.index, t.subindex);
    const std::span<const std::uint8_t> data(t.buffer.data(), t.offset);
    std::uint32_t code = 0;
    if (e == nullptr) {
      code = co::kAbortNoObject;
    } else if (e->bits == 0) {
      code = write_string(t.index, data) ? 0 : co::kAbortTypeLength;
    } else if (t.offset != e->bits / 8U) {
      code = co::kAbortTypeLength;
    } else {
      std::uint32_t v = 0;
      for (std::size_t k = 0; k < t.offset; ++k) v |= std::uint32_t{data[k]} << (8 * k);
      code = write(*e, v);
    }
    if (code != 0) return sdo_abort(t.index, t.subindex, code);
  }
  co::SdoMessage r;
  r.kind = co::SdoKind::kDownloadSegmentResponse;
  r.toggle = t.toggle;
  t.toggle = !t.toggle;
  sdo_reply(r);
}

void SimulatedCia402Drive::handle_sdo(const can::Frame& frame) noexcept {
  const auto m = co::decode_sdo_request(frame.payload());
  if (!m) {
    ++counters_.malformed;
    // A full-length frame with an unknown command specifier gets the standard abort.
    if (frame.len == co::kSdoLength) sdo_abort(0, 0, co::kAbortCommandSpecifier);
    return;
  }
  ++counters_.sdo_requests;
  switch (m->kind) {
    case co::SdoKind::kInitiateUpload: return sdo_initiate_upload(*m);
    case co::SdoKind::kUploadSegment: return sdo_upload_segment(*m);
    case co::SdoKind::kInitiateDownload: return sdo_initiate_download(*m);
    case co::SdoKind::kDownloadSegment: return sdo_download_segment(*m);
    case co::SdoKind::kAbort: transfer_.active = false; return;
    default: return sdo_abort(m->index, m->subindex, co::kAbortCommandSpecifier);
  }
}

// ---- PDOs and SYNC -------------------------------------------------------------------------------

bool SimulatedCia402Drive::handle_rpdo(const can::Frame& frame) noexcept {
  for (std::size_t i = 0; i < kPdos; ++i) {
    const auto comm = static_cast<std::uint16_t>(kRpdoComm + i);
    const std::uint32_t cob = get(comm, 1);
    if ((cob & co::kCobIdInvalid) != 0 || frame.id != (cob & can::kMaxStandardId)) continue;
    if (nmt_ != co::NmtState::kOperational) return true;  // PDOs are only processed when Operational
    const co::PdoMapping m = mapping(static_cast<std::uint16_t>(kRpdoMap + i));
    if (frame.len < m.bytes()) {
      ++counters_.malformed;
      send_emcy(kEmcyPdoLength);
      return true;
    }
    Pdo& p = rpdo_[i];
    std::copy_n(frame.data.begin(), frame.len, p.data.begin());
    p.len = frame.len;
    p.pending = true;
    ++counters_.rpdos;
    since_rpdo_s_ = 0.0;
    if (!is_sync_type(get(comm, 2))) apply_rpdo(i);
    return true;
  }
  return false;
}

void SimulatedCia402Drive::apply_rpdo(std::size_t i) noexcept {
  Pdo& p = rpdo_[i];
  p.pending = false;
  const co::PdoMapping m = mapping(static_cast<std::uint16_t>(kRpdoMap + i));
  std::array<std::uint32_t, co::kMaxPdoEntries> values{};
  if (!co::unpack_pdo(m, std::span<const std::uint8_t>(p.data.data(), p.len), values)) return;
  for (std::size_t k = 0; k < m.count; ++k) {
    if (Entry* e = find(m.entries[k].index, m.entries[k].subindex)) (void)write(*e, values[k]);
  }
}

void SimulatedCia402Drive::send_tpdo(std::size_t i) noexcept {
  const co::PdoMapping m = mapping(static_cast<std::uint16_t>(kTpdoMap + i));
  std::array<std::uint32_t, co::kMaxPdoEntries> values{};
  for (std::size_t k = 0; k < m.count; ++k) values[k] = get(m.entries[k].index, m.entries[k].subindex);
  can::Frame f;
  f.id = get(static_cast<std::uint16_t>(kTpdoComm + i), 1) & can::kMaxStandardId;
  f.len = static_cast<std::uint8_t>(co::pack_pdo(m, std::span<const std::uint32_t>(values.data(), m.count),
                                                 std::span<std::uint8_t, can::kMaxClassicData>(f.data.data(), 8)));
  emit(f);
  ++counters_.tpdos;
}

void SimulatedCia402Drive::handle_sync() noexcept {
  ++counters_.syncs;
  for (std::size_t i = 0; i < kPdos; ++i) {
    if (rpdo_[i].pending && is_sync_type(get(static_cast<std::uint16_t>(kRpdoComm + i), 2))) apply_rpdo(i);
  }
  for (std::size_t i = 0; i < kPdos; ++i) {
    const auto comm = static_cast<std::uint16_t>(kTpdoComm + i);
    const std::uint32_t type = get(comm, 2);
    if (!pdo_valid(comm) || !is_sync_type(type)) continue;
    // Type 0 (acyclic synchronous) is sent on every SYNC here: the drive has no "event" to wait for.
    if (++tpdo_[i].sync_count >= std::max<std::uint32_t>(type, 1)) {
      tpdo_[i].sync_count = 0;
      send_tpdo(i);
    }
  }
}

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
  } else {
    mine = handle_rpdo(frame);
  }
  if (mine) ++counters_.rx_frames;
  return {mine, flush(out)};
}

// ---- the drive -----------------------------------------------------------------------------------

void SimulatedCia402Drive::enter(State s) noexcept {
  if (s == State::kOperationEnabled && state_ != State::kOperationEnabled) {
    // Start from where the joint is, so a stale target never makes it jump.
    set(od::kTargetPosition, 0, get(od::kPositionActual));
    since_rpdo_s_ = 0.0;
    following_error_s_ = 0.0;
    timed_out_ = false;
  }
  state_ = s;
  set(od::kStatusword, 0, statusword());
}

void SimulatedCia402Drive::on_controlword(std::uint16_t cw) noexcept {
  const bool reset_edge = (cw & c402::cw::kFaultReset) != 0 && (last_controlword_ & c402::cw::kFaultReset) == 0;
  last_controlword_ = cw;
  using C = c402::Command;
  const C c = c402::decode_command(cw);
  switch (state_) {
    case State::kFault:
      if (reset_edge) {
        set(od::kErrorCode, 0, 0);
        set(kErrorRegister, 0, 0);
        set(kCia402InjectFaultIndex, 0, 0);
        send_emcy(0x0000);  // error reset
        enter(State::kSwitchOnDisabled);
      }
      break;
    case State::kSwitchOnDisabled:
      if (c == C::kShutdown) enter(State::kReadyToSwitchOn);
      break;
    case State::kReadyToSwitchOn:
      if (c == C::kSwitchOn) enter(State::kSwitchedOn);
      if (c == C::kEnableOperation) enter(State::kOperationEnabled);  // transitions 3 + 4 at once
      if (c == C::kDisableVoltage || c == C::kQuickStop) enter(State::kSwitchOnDisabled);
      break;
    case State::kSwitchedOn:
      if (c == C::kEnableOperation) enter(State::kOperationEnabled);
      if (c == C::kShutdown) enter(State::kReadyToSwitchOn);
      if (c == C::kDisableVoltage || c == C::kQuickStop) enter(State::kSwitchOnDisabled);
      break;
    case State::kOperationEnabled:
      if (c == C::kSwitchOn) enter(State::kSwitchedOn);
      if (c == C::kShutdown) enter(State::kReadyToSwitchOn);
      if (c == C::kDisableVoltage) enter(State::kSwitchOnDisabled);
      if (c == C::kQuickStop) enter(State::kQuickStopActive);
      break;
    case State::kQuickStopActive:
      if (c == C::kDisableVoltage) enter(State::kSwitchOnDisabled);
      if (c == C::kEnableOperation) enter(State::kOperationEnabled);
      break;
    case State::kNotReadyToSwitchOn:
    case State::kFaultReactionActive: break;  // these leave by themselves
  }
}

void SimulatedCia402Drive::raise_fault(std::uint16_t code, std::uint8_t register_bits) noexcept {
  if (state_ == State::kFault || state_ == State::kFaultReactionActive) return;
  ++counters_.faults;
  set(od::kErrorCode, 0, code);
  set(kErrorRegister, 0, kRegisterGeneric | register_bits);
  enter(State::kFaultReactionActive);
  send_emcy(code);
}

std::uint16_t SimulatedCia402Drive::statusword() const noexcept {
  std::uint16_t s = static_cast<std::uint16_t>(c402::encode_state(state_) | c402::sw::kRemote);
  if (state_ == State::kOperationEnabled && following_error_s_ > 0.0) s |= c402::sw::kFollowingError;
  return s;
}

double SimulatedCia402Drive::control_torque(double dt_s) noexcept {
  const double v = velocity_rad_s();
  if (state_ == State::kQuickStopActive) return -params_.kd_nm_s_per_rad * v;  // brake to standstill
  if (state_ != State::kOperationEnabled) return 0.0;
  const auto& s = scaling_;
  const double t_ff = s.torque_from_drive(static_cast<std::int16_t>(get_signed(od::kTorqueOffset)));
  double tau = 0.0;
  switch (c402::decode_mode(static_cast<std::int8_t>(get(od::kModesDisplay))).value_or(c402::Mode::kCyclicSyncTorque)) {
    case c402::Mode::kCyclicSyncPosition: {
      const std::int32_t target = get_signed(od::kTargetPosition);
      const double v_ff = s.velocity_from_drive(get_signed(od::kVelocityOffset));
      tau = params_.kp_nm_per_rad * (s.position_from_drive(target) - position_rad()) +
            params_.kd_nm_s_per_rad * (v_ff - v) + t_ff;
      const std::uint32_t window = get(od::kFollowingErrorWindow);
      const double error = std::abs(static_cast<double>(target) - static_cast<double>(get_signed(od::kPositionActual)));
      following_error_s_ = (window != kFollowingErrorOff && error > window) ? following_error_s_ + dt_s : 0.0;
      if (following_error_s_ * 1000.0 > static_cast<double>(get(od::kFollowingErrorTimeout))) {
        raise_fault(kEmcyFollowingError, kRegisterProfile);
        return 0.0;
      }
      break;
    }
    case c402::Mode::kCyclicSyncVelocity:
      tau = params_.kv_nm_s_per_rad * (s.velocity_from_drive(get_signed(od::kTargetVelocity)) - v) + t_ff;
      break;
    case c402::Mode::kCyclicSyncTorque:
      tau = s.torque_from_drive(static_cast<std::int16_t>(get_signed(od::kTargetTorque))) + t_ff;
      break;
  }
  const double limit = s.torque_from_drive(static_cast<std::int16_t>(get(od::kMaxTorque)));
  return std::clamp(tau, -limit, limit);
}

void SimulatedCia402Drive::update_actuals() noexcept {
  const auto& s = scaling_;
  set(od::kPositionActual, 0, static_cast<std::uint32_t>(s.position_to_drive(position_rad())));
  set(od::kVelocityActual, 0, static_cast<std::uint32_t>(s.velocity_to_drive(velocity_rad_s())));
  set(od::kTorqueActual, 0, static_cast<std::uint16_t>(s.torque_to_drive(torque_nm())));
  set(od::kStatusword, 0, statusword());
}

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
  if (state_ == State::kFaultReactionActive) enter(State::kFault);  // the reaction is: torque off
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
  s += ",\"state\":\"";
  s += c402::state_name(state_);
  s += "\",\"nmt\":\"";
  s += co::nmt_state_name(nmt_);
  s += "\"}";
  return s;
}

}  // namespace servoloop::sim
