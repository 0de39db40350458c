#pragma once
// MIT-mode drive protocol (Ben Katz's Mini Cheetah motor controller, CubeMars AK-series "MIT
// power mode") as a pure codec: fixed-point scaling, the 8-byte command, the special frames and
// the 6/8-byte replies. No state, no allocation, nothing throws; see docs/protocols/mit.md for the
// layout, the model table and where every number comes from.
#include <array>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <string_view>

namespace servoloop::drivers::mit {

/// The protocol's name: its row in drivers::protocols(), `joints.<name>.protocol`, servoloop-sim's
/// `--motor protocol=`.
inline constexpr std::string_view kProtocolName = "mit";

inline constexpr int kPositionBits = 16;  ///< width of the position field (command and reply)
inline constexpr int kVelocityBits = 12;  ///< width of the velocity field (command and reply)
inline constexpr int kGainBits = 12;      ///< width of the kp and kd fields (command)
inline constexpr int kTorqueBits = 12;    ///< width of the torque field (command and reply)

inline constexpr std::size_t kCommandLength = 8;     ///< command and special frames [bytes]
inline constexpr std::size_t kShortReplyLength = 6;  ///< Mini Cheetah reply [bytes]
inline constexpr std::size_t kLongReplyLength = 8;   ///< AK reply with temperature + error [bytes]

/// CAN id replies arrive on by default: Ben Katz's firmware sends them to CAN_MASTER, whose
/// factory value is 0 (the AK manual writes "0X00 + Drive ID" for the same thing).
inline constexpr std::uint32_t kDefaultReplyId = 0;

/// Ranges the fixed-point fields are scaled over; they must match what the drive is configured
/// with, or it decodes different values than were meant. Defaults are the AK80-9's.
struct MitLimits {
  double p_min = -12.5, p_max = 12.5;    ///< position [rad]
  double v_min = -50.0, v_max = 50.0;    ///< velocity [rad/s]
  double kp_min = 0.0, kp_max = 500.0;   ///< stiffness [N m/rad]
  double kd_min = 0.0, kd_max = 5.0;     ///< damping [N m s/rad]
  double t_min = -18.0, t_max = 18.0;    ///< torque [N m]

  /// Every range finite and non-empty (min < max).
  bool is_valid() const noexcept;
  friend bool operator==(const MitLimits&, const MitLimits&) = default;
};

/// Ranges of a known model ("AK80-6", "MiniCheetah", ...; case-insensitive, '_' = '-').
std::optional<MitLimits> model_limits(std::string_view model) noexcept;

/// Names model_limits() accepts, in table order.
std::span<const std::string_view> known_models() noexcept;

/// Ben Katz's float_to_uint: clamp x into [x_min, x_max], then (x - x_min) * (2^bits - 1) / span
/// truncated toward zero. NaN maps to 0. Computed in double (the firmware uses float; the two
/// differ only where the product lands within float rounding of an integer).
std::uint32_t float_to_uint(double x, double x_min, double x_max, int bits) noexcept;

/// Ben Katz's uint_to_float: x * span / (2^bits - 1) + x_min.
double uint_to_float(std::uint32_t x, double x_min, double x_max, int bits) noexcept;

/// One impedance command: tau = kp (p_des - p) + kd (v_des - v) + t_ff, evaluated by the drive.
struct Command {
  double position_rad = 0.0;      ///< p_des [rad]
  double velocity_rad_s = 0.0;    ///< v_des [rad/s]
  double kp_nm_per_rad = 0.0;     ///< [N m/rad]
  double kd_nm_s_per_rad = 0.0;   ///< [N m s/rad]
  double torque_nm = 0.0;         ///< t_ff [N m]
};

/// Bits of EncodeResult::clamped, one per command field.
enum MitField : std::uint8_t {
  kFieldPosition = 1U << 0,
  kFieldVelocity = 1U << 1,
  kFieldKp = 1U << 2,
  kFieldKd = 1U << 3,
  kFieldTorque = 1U << 4,
};

/// What encode_command had to do to the command.
struct EncodeResult {
  std::uint8_t clamped = 0;  ///< MitField bits of the fields that were outside their range
  bool non_finite = false;   ///< a field was NaN/inf: a zero-torque command was encoded instead
};

/// Raw field codes of a command (what travels on the wire).
struct MitCommandCodes {
  std::uint16_t position = 0, velocity = 0, kp = 0, kd = 0, torque = 0;
};

/// Pack raw codes into the 8-byte big-endian nibble layout.
void pack_command(const MitCommandCodes& codes, std::span<std::uint8_t, kCommandLength> out) noexcept;

/// Unpack the raw codes of an 8-byte command.
MitCommandCodes unpack_command(std::span<const std::uint8_t, kCommandLength> in) noexcept;

/// Encode cmd into out (8 bytes). Out-of-range fields are clamped (and reported); a non-finite
/// field anywhere makes the whole frame a zero-torque command (kp = kd = t_ff = 0), because a
/// half-valid command must never produce torque.
EncodeResult encode_command(const MitLimits& limits, const Command& cmd,
                            std::span<std::uint8_t, kCommandLength> out) noexcept;

/// Decode an 8-byte command as the drive does. nullopt for any other length and for the
/// special frames (which the drive never treats as commands).
std::optional<Command> decode_command(const MitLimits& limits,
                                         std::span<const std::uint8_t> data) noexcept;

/// The special frames: seven 0xFF bytes and this code.
enum class MitSpecial : std::uint8_t {
  kEnterMotorMode = 0xFC,  ///< enable the motor (also asks for a reply)
  kExitMotorMode = 0xFD,   ///< disable the motor (back to the menu/rest state)
  kSetZero = 0xFE,         ///< make the present position the zero
};

/// Write a special frame's 8 bytes.
void encode_special(MitSpecial special, std::span<std::uint8_t, kCommandLength> out) noexcept;

/// The special frame data is, if any (exactly 8 bytes, seven 0xFF, then FC/FD/FE).
std::optional<MitSpecial> decode_special(std::span<const std::uint8_t> data) noexcept;

/// Which reply layout a drive sends (or a host accepts).
enum class MitReplyFormat : std::uint8_t {
  kShort6,  ///< id, position, velocity, torque (Mini Cheetah)
  kLong8,   ///< the same + temperature and error code (CubeMars AK)
  kAuto,    ///< accept either (decode side only; encodes as kLong8)
};

/// A decoded reply, in the drive's units.
struct MitReply {
  std::uint8_t motor_id = 0;      ///< byte 0: the replying drive's node id
  double position_rad = 0.0;      ///< [rad]
  double velocity_rad_s = 0.0;    ///< [rad/s]
  double torque_nm = 0.0;         ///< [N m] (the drive's estimate from the q-axis current)
  bool has_status = false;        ///< true for 8-byte replies (temperature and error valid)
  int temperature_c = 0;          ///< byte 6 as a signed byte [deg C] (8-byte replies)
  std::uint8_t error_code = 0;    ///< byte 7 (8-byte replies), see error_code_name()
};

/// Decode a 6- or 8-byte reply; nullopt for any other length.
std::optional<MitReply> decode_reply(const MitLimits& limits,
                                     std::span<const std::uint8_t> data) noexcept;

/// Encode a reply (values clamped into range, NaN as the range minimum); returns its length
/// (6 for kShort6, 8 otherwise). Temperature is clamped to -128..127.
std::size_t encode_reply(const MitLimits& limits, const MitReply& reply, MitReplyFormat format,
                         std::span<std::uint8_t, kLongReplyLength> out) noexcept;

/// Meaning of an AK reply error code (0 "no fault" .. 7 "motor stall"; "unknown" otherwise).
std::string_view error_code_name(std::uint8_t code) noexcept;

}  // namespace servoloop::drivers::mit
