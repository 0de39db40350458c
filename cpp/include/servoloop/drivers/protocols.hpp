#pragma once
// The drive protocols as one table, the way python-can lists its interfaces: each row says what
// a protocol needs from a configuration (node id range, model, `[joints.<name>.drive]` keys),
// how its drive is made, whether its bus carries a SYNC, and how its node is set up before it is
// enabled. The daemon, the simulator and `servoloop check` read protocols from here only; a new
// protocol is its own files plus one row in protocols.cpp. The enable, disable and re-enable
// sequences are the Drive's own encode_enable() / encode_disable() (the loop re-sends
// encode_enable after a controller restart or a bus reopen).
#include <cstdint>
#include <functional>
#include <memory>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "servoloop/can/bus.hpp"
#include "servoloop/core/describe.hpp"
#include "servoloop/drivers/drive.hpp"

namespace servoloop::drivers {

/// `[joints.<name>.drive]`: how a drive's own units map to the joint. Each protocol reads the
/// keys its row lists (ProtocolInfo::drive_keys); a key it does not read has no effect.
struct DriveSettings {
  double gear_ratio = 1.0;              ///< motor turns per joint turn
  double increments_per_rev = 65536.0;  ///< position increments per motor turn (CiA 402 608Fh)
  double rated_torque_nm = 1.0;         ///< motor rated torque (CiA 402 6076h) [N m]
  std::uint32_t heartbeat_ms = 100;     ///< heartbeat the node is told to produce (CiA 1017h) [ms]
  /// The drive's own command timeout [ms]: it stops when its master falls silent this long (the
  /// daemon was killed, the PC lost power). Set and read back at enable where the protocol can
  /// (ODrive axis watchdog, CiA 402 consumer heartbeat 1016h); stated, for MIT mode.
  std::uint32_t timeout_ms = 50;
  /// ODrive: the firmware and hardware versions ("0.6.10", "6.2.0") whose flat_endpoints.json the
  /// endpoint ids below come from; set-up refuses a drive that reports another version.
  std::string firmware = "0.6.10";
  std::string hardware = "6.2.0";
  std::uint32_t watchdog_timeout_endpoint = 200;  ///< ODrive: id of axis0.config.watchdog_timeout
  std::uint32_t enable_watchdog_endpoint = 201;   ///< ODrive: id of axis0.config.enable_watchdog
  std::uint32_t pos_gain_endpoint = 384;             ///< ODrive: id of axis0.controller.config.pos_gain
  std::uint32_t vel_gain_endpoint = 385;             ///< ODrive: id of axis0.controller.config.vel_gain
  std::uint32_t vel_integrator_gain_endpoint = 386;  ///< ODrive: id of axis0.controller.config.vel_integrator_gain
};

namespace detail {
/// "A.B.C" with each part 0..255 (an ODrive firmware or hardware version).
bool version_text(std::string_view text) noexcept;
}  // namespace detail

template <class V, class P>
  requires described_as<P, DriveSettings>
constexpr void describe(V&& v, P& p) {
  v(Param{"gear_ratio", number_above(0, ""), "motor turns per joint turn"}, p.gear_ratio);
  v(Param{"increments_per_rev", number_above(0, ""), "position increments per motor turn (CiA 402 608Fh)"},
    p.increments_per_rev);
  v(Param{"rated_torque", number_above(0, "[N m]"),
          "motor rated torque (CiA 402 6076h); target and actual torque are per mille of it"},
    p.rated_torque_nm);
  v(Param{"heartbeat_ms", integer_in(0, 65535), "heartbeat period the node is told to produce (CiA 1017h); 0 = none"},
    p.heartbeat_ms);
  v(Param{"timeout_ms", integer_in(1, 60000),
          "the drive's own command timeout: it stops on its own when the daemon falls silent this long. Set on "
          "the drive and read back at enable (ODrive axis watchdog, CiA 402 consumer heartbeat 1016h); MIT-mode "
          "firmware cannot be set over CAN, so state its CAN timeout here (required for mit)",
          false, "50 (mit: required)"},
    p.timeout_ms);
  v(Param{"firmware", string_of(detail::version_text, "a version A.B.C such as \"0.6.10\""),
          "ODrive firmware the endpoint ids belong to (its flat_endpoints.json); set-up refuses a drive "
          "reporting another"},
    p.firmware);
  v(Param{"hardware", string_of(detail::version_text, "a version A.B.C such as \"6.2.0\""),
          "ODrive hardware version of that flat_endpoints.json (Get_Version bytes 1..3)"},
    p.hardware);
  v(Param{"watchdog_timeout_endpoint", integer_in(0, 65535), "ODrive endpoint id of axis0.config.watchdog_timeout"},
    p.watchdog_timeout_endpoint);
  v(Param{"enable_watchdog_endpoint", integer_in(0, 65535), "ODrive endpoint id of axis0.config.enable_watchdog"},
    p.enable_watchdog_endpoint);
  v(Param{"pos_gain_endpoint", integer_in(0, 65535),
          "ODrive endpoint id of axis0.controller.config.pos_gain (drive-side gains are written and read back "
          "at set-up)"},
    p.pos_gain_endpoint);
  v(Param{"vel_gain_endpoint", integer_in(0, 65535), "ODrive endpoint id of axis0.controller.config.vel_gain"},
    p.vel_gain_endpoint);
  v(Param{"vel_integrator_gain_endpoint", integer_in(0, 65535),
          "ODrive endpoint id of axis0.controller.config.vel_integrator_gain"},
    p.vel_integrator_gain_endpoint);
}

/// What a configured joint gives a protocol's make_drive.
struct DriveSpec {
  std::uint32_t node_id = 0;   ///< within the row's node id range
  std::string_view model;      ///< as written; a protocol with models checks it
  DriveSettings settings;
  std::uint8_t master_node_id = 127;  ///< node id of the daemon's own heartbeat (CANopen consumer 1016h)
  DriveControl control;               ///< the mode and drive-side gains its controller asks for
};

/// What a protocol's set-up established about the drive's own command timeout.
struct WatchdogCheck {
  bool confirmed = false;  ///< the timeout was set on the drive and read back
  std::string detail;      ///< what was read back, or why it could not be confirmed
};

/// A joint's own bounds, which decide whether its commands fit the protocol's fields.
struct JointBounds {
  double torque_limit_nm = 0.0;       ///< [N m]
  double velocity_limit_rad_s = 0.0;  ///< [rad/s]
};

/// Something a joint's drive-side control asks that its drive cannot carry: the key at fault
/// (a controller key "kp", "kd", "ki", or a joint key "torque_limit", "velocity_limit") and why.
struct ControlProblem {
  std::string key;
  std::string message;
};

/// Frames read while a set-up hook waits for its own answers: other drives' feedback.
using FrameSink = std::function<void(const can::Frame&)>;

/// One drive protocol.
struct ProtocolInfo {
  std::string_view name;          ///< `joints.<name>.protocol` value, Drive::protocol()
  std::string_view doc;           ///< one line for docs and `servoloop check`
  std::uint32_t node_id_min = 0;  ///< lowest node id
  std::uint32_t node_id_max = 0;  ///< highest node id
  bool needs_model = false;       ///< `model` is required (it selects the codec's ranges)
  /// Model names the codec knows; empty = any model is accepted (and ignored).
  std::span<const std::string_view> (*models)() noexcept = nullptr;
  std::span<const std::string_view> drive_keys;  ///< the DriveSettings keys it reads
  bool needs_sync = false;        ///< its bus sends a SYNC after each cycle's commands
  /// Its bus carries the daemon's CANopen heartbeat (DriveSpec::master_node_id), which the
  /// drives consume (1016h) to stop on their own when it stops.
  bool needs_heartbeat = false;
  /// The fault reactions its drives can carry out (joints.<name>.fault.reaction), first = default.
  std::span<const FaultReaction> reactions;
  /// The drive of one joint (set-up time; ConfigError "key: what is wrong" for an unknown model
  /// or bad settings).
  std::unique_ptr<Drive> (*make_drive)(const DriveSpec& spec) = nullptr;
  /// Configures the node over the bus before enable (CiA 402: SDO; ODrive: endpoint writes), the
  /// drive's own command timeout included, which it reads back. Throws ProtocolError/TimeoutError
  /// naming the node when the node does not answer. nullptr = nothing can be set over CAN: the
  /// drive's timeout is what the config states (drive.timeout_ms).
  WatchdogCheck (*set_up)(can::Bus& bus, const Drive& drive, const FrameSink& others) = nullptr;
  /// Its drives honour every command field in every frame (MIT impedance): the mode is what the
  /// host puts in the frame, not a setting of the drive.
  bool impedance = false;
  /// Checks spec.control (mode, gains) against what the protocol's frames and drives can carry
  /// for a joint within `bounds` (gain ranges, feedforward fields); empty = all of it fits.
  std::vector<ControlProblem> (*check_control)(const DriveSpec& spec, const JointBounds& bounds) = nullptr;
  /// True when `reaction` is among reactions.
  bool can_react(FaultReaction reaction) const noexcept;
  /// True when its drives can carry out `reaction` in `mode`. A drive following a position or
  /// velocity target cannot be told zero torque (disable coasts it instead); holding needs a
  /// position target (a position-mode drive holds with its own gains).
  bool can_react(FaultReaction reaction, CommandMode mode) const noexcept;

  /// True when the row reads DriveSettings key `key`.
  bool reads_drive_key(std::string_view key) const noexcept;
  /// "1..127".
  std::string node_id_range() const;
};

/// Every protocol, in documentation order.
std::span<const ProtocolInfo> protocols() noexcept;

/// The protocol called `name`, or nullptr.
const ProtocolInfo* find_protocol(std::string_view name) noexcept;

/// The protocols' names, in the order of protocols() (for choices and messages).
std::span<const std::string_view> protocol_names() noexcept;

}  // namespace servoloop::drivers
