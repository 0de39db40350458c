#include "servoloop/drivers/mit_codec.hpp"

#include <algorithm>
#include <cmath>

namespace servoloop::drivers::mit {
namespace {

struct ModelEntry {
  std::string_view name;
  MitLimits limits;
};

constexpr MitLimits ak(double v_max, double t_max) noexcept {
  return MitLimits{-12.5, 12.5, -v_max, v_max, 0.0, 500.0, 0.0, 5.0, -t_max, t_max};
}

// Sources per row are in docs/protocols/mit.md ("Models").
constexpr std::array<ModelEntry, 9> kModels{{
    {"AK10-9", ak(50.0, 65.0)},
    {"AK60-6", ak(45.0, 15.0)},
    {"AK70-10", ak(50.0, 25.0)},
    {"AK80-6", ak(76.0, 12.0)},
    {"AK80-9", ak(50.0, 18.0)},
    {"AK80-64", ak(8.0, 144.0)},
    {"AK80-6-V1.1", ak(22.5, 12.0)},
    {"AK80-9-V1.1", ak(22.5, 18.0)},
    {"MiniCheetah", ak(65.0, 18.0)},
}};

constexpr std::array<std::string_view, kModels.size()> kModelNames = [] {
  std::array<std::string_view, kModels.size()> names{};
  for (std::size_t i = 0; i < kModels.size(); ++i) names[i] = kModels[i].name;
  return names;
}();

constexpr char fold(char c) noexcept {
  if (c == '_') return '-';
  if (c >= 'A' && c <= 'Z') return static_cast<char>(c - 'A' + 'a');
  return c;
}

bool same_model_name(std::string_view a, std::string_view b) noexcept {
  if (a.size() != b.size()) return false;
  for (std::size_t i = 0; i < a.size(); ++i) {
    if (fold(a[i]) != fold(b[i])) return false;
  }
  return true;
}

bool valid_range(double lo, double hi) noexcept { return std::isfinite(lo) && std::isfinite(hi) && lo < hi; }

constexpr std::uint32_t max_code(int bits) noexcept { return (std::uint32_t{1} << bits) - 1U; }

/// Encode one field, noting in `clamped` whether it was outside [lo, hi].
std::uint16_t encode_field(double x, double lo, double hi, int bits, std::uint8_t field,
                           std::uint8_t& clamped) noexcept {
  if (x < lo || x > hi) clamped = static_cast<std::uint8_t>(clamped | field);
  return static_cast<std::uint16_t>(float_to_uint(x, lo, hi, bits));
}

bool all_finite(const Command& c) noexcept {
  return std::isfinite(c.position_rad) && std::isfinite(c.velocity_rad_s) && std::isfinite(c.kp_nm_per_rad) &&
         std::isfinite(c.kd_nm_s_per_rad) && std::isfinite(c.torque_nm);
}

constexpr std::uint8_t hi8(std::uint32_t v, int shift) noexcept { return static_cast<std::uint8_t>((v >> shift) & 0xFFU); }

}  // namespace

bool MitLimits::is_valid() const noexcept {
  return valid_range(p_min, p_max) && valid_range(v_min, v_max) && valid_range(kp_min, kp_max) &&
         valid_range(kd_min, kd_max) && valid_range(t_min, t_max);
}

std::optional<MitLimits> model_limits(std::string_view model) noexcept {
  for (const auto& entry : kModels) {
    if (same_model_name(entry.name, model)) return entry.limits;
  }
  return std::nullopt;
}

std::span<const std::string_view> known_models() noexcept { return kModelNames; }

std::uint32_t float_to_uint(double x, double x_min, double x_max, int bits) noexcept {
  if (bits <= 0 || bits > 31 || std::isnan(x) || !(x_max > x_min)) return 0;
  const std::uint32_t top = max_code(bits);
  const double span = x_max - x_min;
  const double clamped = std::clamp(x, x_min, x_max);
  // Same operation order as the reference: multiply by (2^bits - 1), then divide by the span.
  const double scaled = (clamped - x_min) * static_cast<double>(top) / span;
  return std::min(static_cast<std::uint32_t>(scaled), top);
}

double uint_to_float(std::uint32_t x, double x_min, double x_max, int bits) noexcept {
  if (bits <= 0 || bits > 31) return x_min;
  const double span = x_max - x_min;
  return static_cast<double>(x) * span / static_cast<double>(max_code(bits)) + x_min;
}

void pack_command(const MitCommandCodes& c, std::span<std::uint8_t, kCommandLength> out) noexcept {
  out[0] = hi8(c.position, 8);
  out[1] = hi8(c.position, 0);
  out[2] = hi8(c.velocity, 4);
  out[3] = static_cast<std::uint8_t>(((c.velocity & 0xFU) << 4) | ((c.kp >> 8) & 0xFU));
  out[4] = hi8(c.kp, 0);
  out[5] = hi8(c.kd, 4);
  out[6] = static_cast<std::uint8_t>(((c.kd & 0xFU) << 4) | ((c.torque >> 8) & 0xFU));
  out[7] = hi8(c.torque, 0);
}

MitCommandCodes unpack_command(std::span<const std::uint8_t, kCommandLength> in) noexcept {
  MitCommandCodes c;
  c.position = static_cast<std::uint16_t>((in[0] << 8) | in[1]);
  c.velocity = static_cast<std::uint16_t>((in[2] << 4) | (in[3] >> 4));
  c.kp = static_cast<std::uint16_t>(((in[3] & 0xFU) << 8) | in[4]);
  c.kd = static_cast<std::uint16_t>((in[5] << 4) | (in[6] >> 4));
  c.torque = static_cast<std::uint16_t>(((in[6] & 0xFU) << 8) | in[7]);
  return c;
}

EncodeResult encode_command(const MitLimits& l, const Command& cmd,
                            std::span<std::uint8_t, kCommandLength> out) noexcept {
  EncodeResult result;
  Command c = cmd;
  if (!all_finite(cmd)) {
    result.non_finite = true;
    c = Command{};  // kp = kd = t_ff = 0: whatever p_des/v_des say, no torque results
  }
  MitCommandCodes codes;
  codes.position = encode_field(c.position_rad, l.p_min, l.p_max, kPositionBits, kFieldPosition, result.clamped);
  codes.velocity = encode_field(c.velocity_rad_s, l.v_min, l.v_max, kVelocityBits, kFieldVelocity, result.clamped);
  codes.kp = encode_field(c.kp_nm_per_rad, l.kp_min, l.kp_max, kGainBits, kFieldKp, result.clamped);
  codes.kd = encode_field(c.kd_nm_s_per_rad, l.kd_min, l.kd_max, kGainBits, kFieldKd, result.clamped);
  codes.torque = encode_field(c.torque_nm, l.t_min, l.t_max, kTorqueBits, kFieldTorque, result.clamped);
  pack_command(codes, out);
  return result;
}

std::optional<Command> decode_command(const MitLimits& l, std::span<const std::uint8_t> data) noexcept {
  if (data.size() != kCommandLength || decode_special(data)) return std::nullopt;
  const MitCommandCodes c = unpack_command(data.first<kCommandLength>());
  Command cmd;
  cmd.position_rad = uint_to_float(c.position, l.p_min, l.p_max, kPositionBits);
  cmd.velocity_rad_s = uint_to_float(c.velocity, l.v_min, l.v_max, kVelocityBits);
  cmd.kp_nm_per_rad = uint_to_float(c.kp, l.kp_min, l.kp_max, kGainBits);
  cmd.kd_nm_s_per_rad = uint_to_float(c.kd, l.kd_min, l.kd_max, kGainBits);
  cmd.torque_nm = uint_to_float(c.torque, l.t_min, l.t_max, kTorqueBits);
  return cmd;
}

void encode_special(MitSpecial special, std::span<std::uint8_t, kCommandLength> out) noexcept {
  std::fill(out.begin(), out.end() - 1, std::uint8_t{0xFF});
  out[kCommandLength - 1] = static_cast<std::uint8_t>(special);
}

std::optional<MitSpecial> decode_special(std::span<const std::uint8_t> data) noexcept {
  if (data.size() != kCommandLength) return std::nullopt;
  for (std::size_t i = 0; i + 1 < kCommandLength; ++i) {
    if (data[i] != 0xFF) return std::nullopt;
  }
  switch (data[kCommandLength - 1]) {
    case 0xFC: return MitSpecial::kEnterMotorMode;
    case 0xFD: return MitSpecial::kExitMotorMode;
    case 0xFE: return MitSpecial::kSetZero;
    default: return std::nullopt;
  }
}

std::optional<MitReply> decode_reply(const MitLimits& l, std::span<const std::uint8_t> data) noexcept {
  if (data.size() != kShortReplyLength && data.size() != kLongReplyLength) return std::nullopt;
  const auto p = static_cast<std::uint32_t>((data[1] << 8) | data[2]);
  const auto v = static_cast<std::uint32_t>((data[3] << 4) | (data[4] >> 4));
  const auto t = static_cast<std::uint32_t>(((data[4] & 0xFU) << 8) | data[5]);
  MitReply r;
  r.motor_id = data[0];
  r.position_rad = uint_to_float(p, l.p_min, l.p_max, kPositionBits);
  r.velocity_rad_s = uint_to_float(v, l.v_min, l.v_max, kVelocityBits);
  r.torque_nm = uint_to_float(t, l.t_min, l.t_max, kTorqueBits);
  if (data.size() == kLongReplyLength) {
    r.has_status = true;
    r.temperature_c = static_cast<int>(static_cast<std::int8_t>(data[6]));
    r.error_code = data[7];
  }
  return r;
}

std::size_t encode_reply(const MitLimits& l, const MitReply& r, MitReplyFormat format,
                         std::span<std::uint8_t, kLongReplyLength> out) noexcept {
  const std::uint32_t p = float_to_uint(r.position_rad, l.p_min, l.p_max, kPositionBits);
  const std::uint32_t v = float_to_uint(r.velocity_rad_s, l.v_min, l.v_max, kVelocityBits);
  const std::uint32_t t = float_to_uint(r.torque_nm, l.t_min, l.t_max, kTorqueBits);
  out[0] = r.motor_id;
  out[1] = hi8(p, 8);
  out[2] = hi8(p, 0);
  out[3] = hi8(v, 4);
  out[4] = static_cast<std::uint8_t>(((v & 0xFU) << 4) | ((t >> 8) & 0xFU));
  out[5] = hi8(t, 0);
  if (format == MitReplyFormat::kShort6) return kShortReplyLength;
  const int temp = std::clamp(r.temperature_c, -128, 127);
  out[6] = static_cast<std::uint8_t>(static_cast<std::int8_t>(temp));
  out[7] = r.error_code;
  return kLongReplyLength;
}

std::string_view error_code_name(std::uint8_t code) noexcept {
  static constexpr std::array<std::string_view, 8> kNames{
      "no fault",      "motor over-temperature", "over-current",            "over-voltage",
      "under-voltage", "encoder fault",          "MOSFET over-temperature", "motor stall"};
  return code < kNames.size() ? kNames[code] : std::string_view{"unknown"};
}

}  // namespace servoloop::drivers::mit
