#include "servoloop/drivers/canopen_codec.hpp"

#include <algorithm>
#include <cstring>

namespace servoloop::drivers::canopen {

namespace {

constexpr std::uint8_t kToggleBit = 0x10;

void put_u16(std::uint8_t* p, std::uint16_t v) noexcept {
  p[0] = static_cast<std::uint8_t>(v);
  p[1] = static_cast<std::uint8_t>(v >> 8);
}
void put_u32(std::uint8_t* p, std::uint32_t v) noexcept {
  for (int i = 0; i < 4; ++i) p[i] = static_cast<std::uint8_t>(v >> (8 * i));
}
std::uint16_t get_u16(const std::uint8_t* p) noexcept {
  return static_cast<std::uint16_t>(p[0] | p[1] << 8);
}
std::uint32_t get_u32(const std::uint8_t* p) noexcept {
  return std::uint32_t{p[0]} | std::uint32_t{p[1]} << 8 | std::uint32_t{p[2]} << 16 | std::uint32_t{p[3]} << 24;
}

bool is_known(NmtCommand c) noexcept {
  switch (c) {
    case NmtCommand::kStart:
    case NmtCommand::kStop:
    case NmtCommand::kEnterPreOperational:
    case NmtCommand::kResetNode:
    case NmtCommand::kResetCommunication: return true;
  }
  return false;
}

bool is_known(NmtState s) noexcept {
  switch (s) {
    case NmtState::kBootUp:
    case NmtState::kStopped:
    case NmtState::kOperational:
    case NmtState::kPreOperational: return true;
  }
  return false;
}

bool is_classic_data(const can::Frame& f) noexcept { return !f.extended && !f.rtr && !f.fd; }

// Initiate messages (both directions) share the layout: flags in byte 0, index, sub, 4 bytes.
void encode_initiate(std::uint8_t specifier, const SdoMessage& m, std::uint8_t* b) noexcept {
  std::uint8_t flags = 0;
  if (m.expedited) {
    const auto n = std::min<std::size_t>(m.data_len, kSdoExpeditedMax);
    flags = static_cast<std::uint8_t>(0x02 | (m.size_indicated ? (0x01 | (kSdoExpeditedMax - n) << 2) : 0));
    std::memcpy(b + 4, m.data.data(), n);
  } else if (m.size_indicated) {
    flags = 0x01;
    put_u32(b + 4, m.size);
  }
  b[0] = static_cast<std::uint8_t>(specifier << 5 | flags);
  put_u16(b + 1, m.index);
  b[3] = m.subindex;
}

void decode_initiate(const std::uint8_t* b, SdoMessage& m) noexcept {
  m.index = get_u16(b + 1);
  m.subindex = b[3];
  m.expedited = (b[0] & 0x02) != 0;
  m.size_indicated = (b[0] & 0x01) != 0;
  if (m.expedited) {
    m.data_len = static_cast<std::uint8_t>(m.size_indicated ? kSdoExpeditedMax - ((b[0] >> 2) & 0x03) : kSdoExpeditedMax);
    std::memcpy(m.data.data(), b + 4, m.data_len);
    m.size = m.data_len;
  } else if (m.size_indicated) {
    m.size = get_u32(b + 4);
  }
}

// Segments with data (download request, upload response): t, n (unused bytes), c.
void encode_data_segment(std::uint8_t specifier, const SdoMessage& m, std::uint8_t* b) noexcept {
  const auto n = std::min<std::size_t>(m.data_len, kSdoSegmentMax);
  b[0] = static_cast<std::uint8_t>(specifier << 5 | (m.toggle ? kToggleBit : 0) | (kSdoSegmentMax - n) << 1 |
                                   (m.last ? 1 : 0));
  std::memcpy(b + 1, m.data.data(), n);
}

void decode_data_segment(const std::uint8_t* b, SdoMessage& m) noexcept {
  m.toggle = (b[0] & kToggleBit) != 0;
  m.last = (b[0] & 0x01) != 0;
  m.data_len = static_cast<std::uint8_t>(kSdoSegmentMax - ((b[0] >> 1) & 0x07));
  std::memcpy(m.data.data(), b + 1, m.data_len);
}

void decode_abort(const std::uint8_t* b, SdoMessage& m) noexcept {
  m.index = get_u16(b + 1);
  m.subindex = b[3];
  m.abort_code = get_u32(b + 4);
}

constexpr std::array<std::pair<std::uint32_t, std::string_view>, 31> kAbortTable{{
    {0x05030000, "Toggle bit not alternated"},
    {0x05040000, "SDO protocol timed out"},
    {0x05040001, "Client/server command specifier not valid or unknown"},
    {0x05040002, "Invalid block size"},
    {0x05040003, "Invalid sequence number"},
    {0x05040004, "CRC error"},
    {0x05040005, "Out of memory"},
    {0x06010000, "Unsupported access to an object"},
    {0x06010001, "Attempt to read a write only object"},
    {0x06010002, "Attempt to write a read only object"},
    {0x06020000, "Object does not exist in the object dictionary"},
    {0x06040041, "Object cannot be mapped to the PDO"},
    {0x06040042, "The number and length of the objects to be mapped would exceed PDO length"},
    {0x06040043, "General parameter incompatibility reason"},
    {0x06040047, "General internal incompatibility in the device"},
    {0x06060000, "Access failed due to a hardware error"},
    {0x06070010, "Data type does not match, length of service parameter does not match"},
    {0x06070012, "Data type does not match, length of service parameter too high"},
    {0x06070013, "Data type does not match, length of service parameter too low"},
    {0x06090011, "Sub-index does not exist"},
    {0x06090030, "Invalid value for parameter (download only)"},
    {0x06090031, "Value of parameter written too high (download only)"},
    {0x06090032, "Value of parameter written too low (download only)"},
    {0x06090036, "Maximum value is less than minimum value"},
    {0x060A0023, "Resource not available: SDO connection"},
    {0x08000000, "General error"},
    {0x08000020, "Data cannot be transferred or stored to the application"},
    {0x08000021, "Data cannot be transferred or stored to the application because of local control"},
    {0x08000022, "Data cannot be transferred or stored to the application because of the present device state"},
    {0x08000023, "Object dictionary dynamic generation fails or no object dictionary is present"},
    {0x08000024, "No data available"},
}};

}  // namespace

// ---- NMT, heartbeat, SYNC, EMCY --------------------------------------------------------------

void encode_nmt(NmtCommand command, std::uint8_t node, can::Frame& out) noexcept {
  const std::array<std::uint8_t, 2> b{static_cast<std::uint8_t>(command), node};
  out = can::Frame::classic(kNmtId, b);
}

std::optional<NmtMessage> decode_nmt(const can::Frame& f) noexcept {
  if (!is_classic_data(f) || f.id != kNmtId || f.len != 2) return std::nullopt;
  const auto command = static_cast<NmtCommand>(f.data[0]);
  if (!is_known(command) || f.data[1] > kMaxNodeId) return std::nullopt;
  return NmtMessage{command, f.data[1]};
}

std::string_view nmt_command_name(NmtCommand command) noexcept {
  switch (command) {
    case NmtCommand::kStart: return "start";
    case NmtCommand::kStop: return "stop";
    case NmtCommand::kEnterPreOperational: return "enter pre-operational";
    case NmtCommand::kResetNode: return "reset node";
    case NmtCommand::kResetCommunication: return "reset communication";
  }
  return "unknown";
}

void encode_heartbeat(std::uint8_t node, NmtState state, can::Frame& out) noexcept {
  const std::array<std::uint8_t, 1> b{static_cast<std::uint8_t>(state)};
  out = can::Frame::classic(kHeartbeatBase + node, b);
}

std::optional<Heartbeat> decode_heartbeat(const can::Frame& f) noexcept {
  if (!is_classic_data(f) || f.id <= kHeartbeatBase || f.id > kHeartbeatBase + kMaxNodeId || f.len != 1) {
    return std::nullopt;
  }
  const auto state = static_cast<NmtState>(f.data[0] & 0x7F);
  if (!is_known(state)) return std::nullopt;
  return Heartbeat{static_cast<std::uint8_t>(f.id - kHeartbeatBase), state, (f.data[0] & 0x80) != 0};
}

std::string_view nmt_state_name(NmtState state) noexcept {
  switch (state) {
    case NmtState::kBootUp: return "boot-up";
    case NmtState::kStopped: return "stopped";
    case NmtState::kOperational: return "operational";
    case NmtState::kPreOperational: return "pre-operational";
  }
  return "unknown";
}

void encode_sync(can::Frame& out, std::uint32_t cob_id) noexcept {
  out = can::Frame{};  // not Frame::classic: memcpy from an empty span's null pointer is UB
  out.id = cob_id;
}

bool is_sync(const can::Frame& f) noexcept {
  return is_classic_data(f) && f.id == kSyncId && (f.len == 0 || (f.len == 1 && f.data[0] >= 1 && f.data[0] <= 240));
}

void encode_emcy(const Emcy& e, can::Frame& out) noexcept {
  std::array<std::uint8_t, 8> b{};
  put_u16(b.data(), e.error_code);
  b[2] = e.error_register;
  std::memcpy(b.data() + 3, e.vendor.data(), e.vendor.size());
  out = can::Frame::classic(kEmcyBase + e.node, b);
}

std::optional<Emcy> decode_emcy(const can::Frame& f) noexcept {
  if (!is_classic_data(f) || f.id <= kEmcyBase || f.id > kEmcyBase + kMaxNodeId || f.len != 8) return std::nullopt;
  Emcy e;
  e.node = static_cast<std::uint8_t>(f.id - kEmcyBase);
  e.error_code = get_u16(f.data.data());
  e.error_register = f.data[2];
  std::memcpy(e.vendor.data(), f.data.data() + 3, e.vendor.size());
  return e;
}

// ---- SDO ---------------------------------------------------------------------------------------

void encode_sdo(const SdoMessage& m, std::span<std::uint8_t, kSdoLength> out) noexcept {
  std::uint8_t* b = out.data();
  std::memset(b, 0, kSdoLength);
  switch (m.kind) {
    case SdoKind::kInitiateDownload: encode_initiate(1, m, b); break;
    case SdoKind::kInitiateUploadResponse: encode_initiate(2, m, b); break;
    case SdoKind::kDownloadSegment: encode_data_segment(0, m, b); break;
    case SdoKind::kUploadSegmentResponse: encode_data_segment(0, m, b); break;
    case SdoKind::kInitiateUpload:
    case SdoKind::kInitiateDownloadResponse:
      b[0] = m.kind == SdoKind::kInitiateUpload ? 0x40 : 0x60;
      put_u16(b + 1, m.index);
      b[3] = m.subindex;
      break;
    case SdoKind::kUploadSegment: b[0] = static_cast<std::uint8_t>(0x60 | (m.toggle ? kToggleBit : 0)); break;
    case SdoKind::kDownloadSegmentResponse: b[0] = static_cast<std::uint8_t>(0x20 | (m.toggle ? kToggleBit : 0)); break;
    case SdoKind::kAbort:
      b[0] = 0x80;
      put_u16(b + 1, m.index);
      b[3] = m.subindex;
      put_u32(b + 4, m.abort_code);
      break;
  }
}

std::optional<SdoMessage> decode_sdo_request(std::span<const std::uint8_t> data) noexcept {
  if (data.size() != kSdoLength) return std::nullopt;
  const std::uint8_t* b = data.data();
  SdoMessage m;
  switch (b[0] >> 5) {
    case 0: m.kind = SdoKind::kDownloadSegment; decode_data_segment(b, m); break;
    case 1: m.kind = SdoKind::kInitiateDownload; decode_initiate(b, m); break;
    case 2: m.kind = SdoKind::kInitiateUpload; m.index = get_u16(b + 1); m.subindex = b[3]; break;
    case 3: m.kind = SdoKind::kUploadSegment; m.toggle = (b[0] & kToggleBit) != 0; break;
    case 4: m.kind = SdoKind::kAbort; decode_abort(b, m); break;
    default: return std::nullopt;  // block transfers (5, 6) and 7 are not supported
  }
  return m;
}

std::optional<SdoMessage> decode_sdo_response(std::span<const std::uint8_t> data) noexcept {
  if (data.size() != kSdoLength) return std::nullopt;
  const std::uint8_t* b = data.data();
  SdoMessage m;
  switch (b[0] >> 5) {
    case 0: m.kind = SdoKind::kUploadSegmentResponse; decode_data_segment(b, m); break;
    case 1: m.kind = SdoKind::kDownloadSegmentResponse; m.toggle = (b[0] & kToggleBit) != 0; break;
    case 2: m.kind = SdoKind::kInitiateUploadResponse; decode_initiate(b, m); break;
    case 3: m.kind = SdoKind::kInitiateDownloadResponse; m.index = get_u16(b + 1); m.subindex = b[3]; break;
    case 4: m.kind = SdoKind::kAbort; decode_abort(b, m); break;
    default: return std::nullopt;
  }
  return m;
}

SdoMessage sdo_upload_request(std::uint16_t index, std::uint8_t subindex) noexcept {
  SdoMessage m;
  m.kind = SdoKind::kInitiateUpload;
  m.index = index;
  m.subindex = subindex;
  return m;
}

SdoMessage sdo_download_request(std::uint16_t index, std::uint8_t subindex,
                                std::span<const std::uint8_t> data) noexcept {
  SdoMessage m;
  m.kind = SdoKind::kInitiateDownload;
  m.index = index;
  m.subindex = subindex;
  m.size_indicated = true;
  m.size = static_cast<std::uint32_t>(data.size());
  if (data.size() <= kSdoExpeditedMax) {
    m.expedited = true;
    m.data_len = static_cast<std::uint8_t>(data.size());
    std::copy(data.begin(), data.end(), m.data.begin());
  }
  return m;
}

SdoMessage sdo_segment(SdoKind kind, bool toggle, bool last, std::span<const std::uint8_t> chunk) noexcept {
  SdoMessage m;
  m.kind = kind;
  m.toggle = toggle;
  m.last = last;
  m.data_len = static_cast<std::uint8_t>(std::min(chunk.size(), kSdoSegmentMax));
  std::copy_n(chunk.begin(), m.data_len, m.data.begin());
  return m;
}

SdoMessage sdo_abort(std::uint16_t index, std::uint8_t subindex, std::uint32_t code) noexcept {
  SdoMessage m;
  m.kind = SdoKind::kAbort;
  m.index = index;
  m.subindex = subindex;
  m.abort_code = code;
  return m;
}

std::string_view sdo_abort_text(std::uint32_t code) noexcept {
  const auto it = std::lower_bound(kAbortTable.begin(), kAbortTable.end(), code,
                                   [](const auto& row, std::uint32_t c) { return row.first < c; });
  return (it != kAbortTable.end() && it->first == code) ? it->second : "Unknown abort code";
}

std::span<const std::pair<std::uint32_t, std::string_view>> sdo_abort_table() noexcept { return kAbortTable; }

// ---- PDO ---------------------------------------------------------------------------------------

std::size_t PdoMapping::bytes() const noexcept {
  std::size_t bits = 0;
  for (const auto& e : used()) bits += e.bits;
  return bits / 8;
}

bool PdoMapping::is_valid() const noexcept {
  if (count > kMaxPdoEntries) return false;
  for (const auto& e : used()) {
    if (e.bits != 8 && e.bits != 16 && e.bits != 32) return false;
  }
  return bytes() <= can::kMaxClassicData;
}

int PdoMapping::find(std::uint16_t index, std::uint8_t subindex) const noexcept {
  for (std::size_t i = 0; i < count && i < kMaxPdoEntries; ++i) {
    if (entries[i].index == index && entries[i].subindex == subindex) return static_cast<int>(i);
  }
  return -1;
}

bool PdoMapping::add(PdoMapEntry e) noexcept {
  if (count >= kMaxPdoEntries) return false;
  entries[count++] = e;
  return true;
}

std::size_t pack_pdo(const PdoMapping& mapping, std::span<const std::uint32_t> values,
                     std::span<std::uint8_t, can::kMaxClassicData> out) noexcept {
  if (!mapping.is_valid() || values.size() != mapping.count) return 0;
  std::size_t at = 0;
  for (std::size_t i = 0; i < mapping.count; ++i) {
    for (std::size_t k = 0; k < mapping.entries[i].bits / 8U; ++k) {
      out[at++] = static_cast<std::uint8_t>(values[i] >> (8 * k));
    }
  }
  return at;
}

bool unpack_pdo(const PdoMapping& mapping, std::span<const std::uint8_t> data,
                std::span<std::uint32_t> values) noexcept {
  if (!mapping.is_valid() || data.size() < mapping.bytes() || values.size() < mapping.count) return false;
  std::size_t at = 0;
  for (std::size_t i = 0; i < mapping.count; ++i) {
    std::uint32_t v = 0;
    for (std::size_t k = 0; k < mapping.entries[i].bits / 8U; ++k) v |= std::uint32_t{data[at++]} << (8 * k);
    values[i] = v;
  }
  return true;
}

std::int32_t sign_extend(std::uint32_t raw, std::uint8_t bits) noexcept {
  switch (bits) {
    case 8: return static_cast<std::int8_t>(raw);
    case 16: return static_cast<std::int16_t>(raw);
    default: return static_cast<std::int32_t>(raw);
  }
}

}  // namespace servoloop::drivers::canopen
