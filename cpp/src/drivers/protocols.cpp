// The protocol table: one row per drive protocol, its make_drive and its node set-up.
#include "servoloop/drivers/protocols.hpp"

#include <algorithm>
#include <array>
#include <numbers>
#include <optional>
#include <string>
#include <vector>

#include "servoloop/core/error.hpp"
#include "servoloop/drivers/canopen_sdo_client.hpp"
#include "servoloop/drivers/cia402_drive.hpp"
#include "servoloop/drivers/mit_codec.hpp"
#include "servoloop/drivers/mit_drive.hpp"
#include "servoloop/drivers/odrive_drive.hpp"
#include "servoloop/drivers/odrive_endpoint_client.hpp"

namespace servoloop::drivers {
namespace {

// --- MIT mode: the model selects the codec's ranges; no drive keys, no set-up ----------------

std::unique_ptr<Drive> make_mit(const DriveSpec& spec) {
  const auto limits = mit::model_limits(spec.model);
  if (!limits) throw ConfigError("model: unknown MIT-mode model '" + std::string(spec.model) + "'");
  MitDriveParams p;
  p.node_id = spec.node_id;
  p.limits = *limits;
  return std::make_unique<MitDrive>(p);
}

// A number as the messages show it ("0.5", "500").
std::string shown(double v) {
  std::string t = std::to_string(v);
  t.erase(t.find_last_not_of('0') + 1);
  if (!t.empty() && t.back() == '.') t.pop_back();
  return t;
}

// The drive takes kp and kd in every frame within its model's 12-bit ranges; it has no integrator.
std::vector<ControlProblem> check_mit_control(const DriveSpec& spec, const JointBounds& bounds) {
  const DriveControl& c = spec.control;
  const auto limits = mit::model_limits(spec.model);
  if (c.mode == CommandMode::kTorque || !limits) return {};
  std::vector<ControlProblem> out;
  const std::string model(spec.model);
  if (c.mode == CommandMode::kPosition && !(c.kp_nm_per_rad > 0.0)) {
    out.push_back({"kp", "required > 0 for a drive_position joint on an MIT drive: its PD law is the position loop"});
  }
  if (c.mode == CommandMode::kVelocity && c.kp_nm_per_rad != 0.0) {
    out.push_back({"kp", "must be 0 for a drive_velocity joint: an MIT drive with kp > 0 pulls toward a position"});
  }
  if (c.mode == CommandMode::kVelocity && !(c.kd_nm_s_per_rad > 0.0)) {
    out.push_back({"kd", "required > 0 for a drive_velocity joint on an MIT drive: its damping is the velocity loop"});
  }
  if (c.kp_nm_per_rad > limits->kp_max) {
    out.push_back({"kp", shown(c.kp_nm_per_rad) + " N m/rad is beyond " + model + "'s kp field (" + shown(limits->kp_min) +
                             ".." + shown(limits->kp_max) + " N m/rad)"});
  }
  if (c.kd_nm_s_per_rad > limits->kd_max) {
    out.push_back({"kd", shown(c.kd_nm_s_per_rad) + " N m s/rad is beyond " + model + "'s kd field (" +
                             shown(limits->kd_min) + ".." + shown(limits->kd_max) + " N m s/rad)"});
  }
  if (c.ki_nm_per_rad != 0.0) out.push_back({"ki", "must be 0: MIT drives have no integrator"});
  if (bounds.velocity_limit_rad_s > limits->v_max) {
    out.push_back({"velocity_limit", shown(bounds.velocity_limit_rad_s) + " rad/s is beyond " + model +
                                         "'s v_des field (" + shown(limits->v_max) + " rad/s)"});
  }
  return out;
}

// --- ODrive CANSimple: torque, velocity or position control, gains given at enable -----------

// "A.B.C" -> its three parts (0..255 each), or nothing.
std::optional<std::array<std::uint8_t, 3>> version_parts(std::string_view text) noexcept {
  std::array<std::uint8_t, 3> out{};
  for (std::size_t k = 0; k < 3; ++k) {
    const std::size_t dot = k < 2 ? text.find('.') : text.size();
    if (dot == std::string_view::npos || dot == 0 || dot > 3) return std::nullopt;
    unsigned value = 0;
    for (const char c : text.substr(0, dot)) {
      if (c < '0' || c > '9') return std::nullopt;
      value = value * 10 + static_cast<unsigned>(c - '0');
    }
    if (value > 255) return std::nullopt;
    out[k] = static_cast<std::uint8_t>(value);
    text = k < 2 ? text.substr(dot + 1) : std::string_view{};
  }
  return out;
}

// The config's versions and ids of the flat_endpoints.json the endpoint ids come from.
odrive::EndpointIds endpoint_ids_of(const DriveSettings& s) {
  const auto fw = version_parts(s.firmware);
  const auto hw = version_parts(s.hardware);
  if (!fw) throw ConfigError("drive.firmware: '" + s.firmware + "' is not a version A.B.C");
  if (!hw) throw ConfigError("drive.hardware: '" + s.hardware + "' is not a version A.B.C");
  odrive::EndpointIds e;
  e.firmware = {(*fw)[0], (*fw)[1], (*fw)[2]};
  e.hardware = {(*hw)[0], (*hw)[1], (*hw)[2]};
  e.watchdog_timeout_id = static_cast<std::uint16_t>(s.watchdog_timeout_endpoint);
  e.enable_watchdog_id = static_cast<std::uint16_t>(s.enable_watchdog_endpoint);
  e.pos_gain_id = static_cast<std::uint16_t>(s.pos_gain_endpoint);
  e.vel_gain_id = static_cast<std::uint16_t>(s.vel_gain_endpoint);
  e.vel_integrator_gain_id = static_cast<std::uint16_t>(s.vel_integrator_gain_endpoint);
  return e;
}

OdriveCommandMode odrive_mode_of(CommandMode mode) noexcept {
  switch (mode) {
    case CommandMode::kPosition: return OdriveCommandMode::kPosition;
    case CommandMode::kVelocity: return OdriveCommandMode::kVelocity;
    case CommandMode::kTorque: break;
  }
  return OdriveCommandMode::kTorque;
}

// Joint-side stiffness and damping as the firmware's P position / PI velocity cascade: with
// vel_gain = kd and pos_gain = kp / kd its torque is kp e + kd (v_ff - v) (+ the integrator), the
// MIT impedance law. Motor side: a joint rad/s is gear / (2 pi) motor turn/s and a joint N m is
// gear motor N m, so velocity gains scale by 2 pi / gear^2; pos_gain [(turn/s)/turn] does not.
std::optional<OdriveGains> odrive_gains_of(const DriveControl& c, double gear_ratio) {
  if (c.kd_nm_s_per_rad <= 0.0) return std::nullopt;  // the drive's own tuning (config.cpp checks kp too)
  const double per_motor = 2.0 * std::numbers::pi / (gear_ratio * gear_ratio);
  OdriveGains g;
  g.pos_gain = c.mode == CommandMode::kPosition ? static_cast<float>(c.kp_nm_per_rad / c.kd_nm_s_per_rad) : 0.0F;
  g.vel_gain = static_cast<float>(c.kd_nm_s_per_rad * per_motor);
  g.vel_integrator_gain = static_cast<float>(c.ki_nm_per_rad * per_motor);
  return g;
}

// Gains all 0 leave the axis's own; else they map onto the cascade (odrive_gains_of). In position
// mode the feedforwards travel as int16 x 0.001 (Set_Input_Pos), so the joint's limits must fit.
std::vector<ControlProblem> check_odrive_control(const DriveSpec& spec, const JointBounds& bounds) {
  const DriveControl& c = spec.control;
  if (c.mode == CommandMode::kTorque) return {};
  std::vector<ControlProblem> out;
  const bool given = c.kp_nm_per_rad != 0.0 || c.kd_nm_s_per_rad != 0.0 || c.ki_nm_per_rad != 0.0;
  if (given && !(c.kd_nm_s_per_rad > 0.0)) {
    out.push_back({"kd", "required > 0 with kp or ki on an ODrive (vel_gain = kd, pos_gain = kp / kd), or all 0 "
                         "to keep the axis's own gains"});
  }
  if (given && c.mode == CommandMode::kPosition && !(c.kp_nm_per_rad > 0.0)) {
    out.push_back({"kp", "required > 0 with kd on a drive_position ODrive joint (pos_gain = kp / kd)"});
  }
  if (c.mode == CommandMode::kVelocity && c.kp_nm_per_rad != 0.0) {
    out.push_back({"kp", "must be 0 for a drive_velocity joint: VELOCITY_CONTROL has no position gain"});
  }
  if (c.mode == CommandMode::kPosition) {
    const double g = spec.settings.gear_ratio;
    const double field = 32.767;  // int16 x 0.001
    if (bounds.torque_limit_nm / g > field) {
      out.push_back({"torque_limit", shown(bounds.torque_limit_nm) + " N m is " + shown(bounds.torque_limit_nm / g) +
                                         " N m at the motor, beyond Set_Input_Pos's Torque_FF (int16 x 0.001 N m: " +
                                         "at most 32.767 N m)"});
    }
    const double turns_s = bounds.velocity_limit_rad_s * g / (2.0 * std::numbers::pi);
    if (turns_s > field) {
      out.push_back({"velocity_limit", shown(bounds.velocity_limit_rad_s) + " rad/s is " + shown(turns_s) +
                                           " turn/s at the motor, beyond Set_Input_Pos's Vel_FF (int16 x 0.001 " +
                                           "turn/s: at most 32.767 turn/s)"});
    }
  }
  return out;
}

std::unique_ptr<Drive> make_odrive(const DriveSpec& spec) {
  OdriveDriveParams p;
  p.node_id = spec.node_id;
  p.gear_ratio = spec.settings.gear_ratio;
  p.mode = odrive_mode_of(spec.control.mode);
  p.gains = odrive_gains_of(spec.control, spec.settings.gear_ratio);
  p.watchdog_timeout_ms = spec.settings.timeout_ms;
  p.endpoints = endpoint_ids_of(spec.settings);
  return std::make_unique<OdriveDrive>(p);
}

// --- CiA 402 over CANopen: cyclic synchronous torque, position or velocity, set up over SDO,
// RPDOs latched on SYNC; the drive's own tuning is never touched --------------------------------

cia402::Mode cia402_mode_of(CommandMode mode) noexcept {
  switch (mode) {
    case CommandMode::kPosition: return cia402::Mode::kCyclicSyncPosition;
    case CommandMode::kVelocity: return cia402::Mode::kCyclicSyncVelocity;
    case CommandMode::kTorque: break;
  }
  return cia402::Mode::kCyclicSyncTorque;
}

std::unique_ptr<Drive> make_cia402(const DriveSpec& spec) {
  Cia402DriveParams p;
  p.node_id = static_cast<std::uint8_t>(spec.node_id);
  p.mode = cia402_mode_of(spec.control.mode);
  p.rpdos = feedforward_rpdos(p.mode);
  p.scaling.increments_per_rev = spec.settings.increments_per_rev;
  p.scaling.gear_ratio = spec.settings.gear_ratio;
  p.scaling.rated_torque_nm = spec.settings.rated_torque_nm;
  p.heartbeat_ms = static_cast<std::uint16_t>(spec.settings.heartbeat_ms);
  // The drive stops on its own (6007h, quick stop by default) when the daemon's heartbeat stops.
  if (spec.master_node_id == spec.node_id) {
    throw ConfigError("node_id: " + std::to_string(spec.node_id) +
                      " is the node id of the daemon's own CANopen heartbeat (accepted: any other node id 1..127)");
  }
  p.master_node_id = spec.master_node_id;
  p.consumer_timeout_ms = static_cast<std::uint16_t>(spec.settings.timeout_ms);  // the schema allows 1..60000
  return std::make_unique<Cia402Drive>(p);
}

// A CiA 402 drive keeps its own position and velocity tuning: nothing of it is set over CAN.
std::vector<ControlProblem> check_cia402_control(const DriveSpec& spec, const JointBounds&) {
  const DriveControl& c = spec.control;
  std::vector<ControlProblem> out;
  const char* why = "must be 0 (or left out) for a cia402 joint: the drive keeps its own tuning, which servoloop "
                    "does not set over CAN";
  if (c.kp_nm_per_rad != 0.0) out.push_back({"kp", why});
  if (c.kd_nm_s_per_rad != 0.0) out.push_back({"kd", why});
  if (c.ki_nm_per_rad != 0.0) out.push_back({"ki", why});
  return out;
}

WatchdogCheck set_up_cia402(can::Bus& bus, const Drive& drive, const FrameSink& others) {
  const auto& cia = static_cast<const Cia402Drive&>(drive);  // make_cia402 made it
  canopen::SdoClient sdo(bus, cia.params().node_id, {.on_frame = others});
  return setup_cia402_node(bus, sdo, cia);
}

WatchdogCheck set_up_odrive(can::Bus& bus, const Drive& drive, const FrameSink& others) {
  const auto& od = static_cast<const OdriveDrive&>(drive);  // make_odrive made it
  odrive::EndpointClient client(bus, od.params().node_id, {.on_frame = others});
  WatchdogCheck check = odrive::set_up_watchdog(client, od.params().endpoints, od.params().watchdog_timeout_ms);
  if (const auto& gains = od.params().gains) {
    check.detail += "; ";
    check.detail += odrive::set_up_gains(client, od.params().endpoints, gains->pos_gain, gains->vel_gain,
                                         gains->vel_integrator_gain, od.params().mode == OdriveCommandMode::kPosition);
  }
  return check;
}

using enum FaultReaction;
constexpr std::array kMitReactions{kDamp, kHold, kZeroTorque, kDisable};
constexpr std::array kOdriveReactions{kDamp, kZeroTorque, kDisable};
constexpr std::array kCia402Reactions{kDamp, kQuickStop, kZeroTorque, kDisable};

std::span<const std::string_view> no_models() noexcept { return {}; }

constexpr std::array<std::string_view, 1> kMitDriveKeys{"timeout_ms"};
constexpr std::array<std::string_view, 9> kOdriveDriveKeys{
    "gear_ratio", "timeout_ms", "firmware", "hardware", "watchdog_timeout_endpoint", "enable_watchdog_endpoint",
    "pos_gain_endpoint", "vel_gain_endpoint", "vel_integrator_gain_endpoint"};
constexpr std::array<std::string_view, 5> kCia402DriveKeys{"gear_ratio", "increments_per_rev", "rated_torque",
                                                            "heartbeat_ms", "timeout_ms"};

constexpr std::array kProtocols{
    ProtocolInfo{.name = MitDrive::kProtocol,
                 .doc = "MIT mode (Mini Cheetah, CubeMars AK): position, velocity, gains and torque in one frame",
                 .node_id_min = 1,
                 .node_id_max = 127,
                 .needs_model = true,
                 .models = mit::known_models,
                 .drive_keys = kMitDriveKeys,
                 .reactions = kMitReactions,
                 .make_drive = make_mit,
                 .impedance = true,
                 .check_control = check_mit_control},
    ProtocolInfo{.name = OdriveDrive::kProtocol,
                 .doc = "ODrive CANSimple 0.6: torque, velocity or position control (PASSTHROUGH input)",
                 .node_id_min = 0,
                 .node_id_max = 62,  // 63 is the broadcast id
                 .models = no_models,
                 .drive_keys = kOdriveDriveKeys,
                 .reactions = kOdriveReactions,
                 .make_drive = make_odrive,
                 .set_up = set_up_odrive,
                 .check_control = check_odrive_control},
    ProtocolInfo{.name = Cia402Drive::kProtocol,
                 .doc = "CiA 402 over CANopen: cyclic synchronous torque, velocity or position (6060h = 10, 9, 8), RPDO then SYNC",
                 .node_id_min = 1,
                 .node_id_max = 127,
                 .models = no_models,
                 .drive_keys = kCia402DriveKeys,
                 .needs_sync = true,
                 .needs_heartbeat = true,
                 .reactions = kCia402Reactions,
                 .make_drive = make_cia402,
                 .set_up = set_up_cia402,
                 .check_control = check_cia402_control},
};

constexpr std::array<std::string_view, kProtocols.size()> kNames = [] {
  std::array<std::string_view, kProtocols.size()> names{};
  for (std::size_t i = 0; i < kProtocols.size(); ++i) names[i] = kProtocols[i].name;
  return names;
}();

}  // namespace

bool ProtocolInfo::reads_drive_key(std::string_view key) const noexcept {
  return std::find(drive_keys.begin(), drive_keys.end(), key) != drive_keys.end();
}

bool detail::version_text(std::string_view text) noexcept { return version_parts(text).has_value(); }

bool ProtocolInfo::can_react(FaultReaction reaction) const noexcept {
  return std::find(reactions.begin(), reactions.end(), reaction) != reactions.end();
}

bool ProtocolInfo::can_react(FaultReaction reaction, CommandMode mode) const noexcept {
  if (impedance || mode == CommandMode::kTorque) return can_react(reaction);
  if (reaction == FaultReaction::kZeroTorque) return false;
  if (reaction == FaultReaction::kHold) return mode == CommandMode::kPosition;
  return can_react(reaction);
}

std::string ProtocolInfo::node_id_range() const {
  return std::to_string(node_id_min) + ".." + std::to_string(node_id_max);
}

std::span<const ProtocolInfo> protocols() noexcept { return kProtocols; }

const ProtocolInfo* find_protocol(std::string_view name) noexcept {
  for (const ProtocolInfo& p : kProtocols) {
    if (p.name == name) return &p;
  }
  return nullptr;
}

std::span<const std::string_view> protocol_names() noexcept { return kNames; }

}  // namespace servoloop::drivers
