#pragma once
// ODrive CANSimple (firmware 0.6 layout) as a pure codec: arbitration ids, the message structs in
// the firmware's own units (turns, turns/s, N m at the motor, A, V, deg C), little-endian packing
// exactly as the firmware reads and writes it, and the enums with their names. No state, no
// allocation, nothing throws. See docs/protocols/odrive.md for the layout, the sources and the
// differences to firmware 0.5.
#include <array>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <variant>

#include "servoloop/can/frame.hpp"

namespace servoloop::drivers::odrive {

/// The protocol's name: its row in drivers::protocols(), `joints.<name>.protocol`, servoloop-sim's
/// `--motor protocol=`.
inline constexpr std::string_view kProtocolName = "odrive";

inline constexpr unsigned kCmdBits = 5;                 ///< low bits of the id: command
inline constexpr std::uint32_t kCmdMask = 0x1F;         ///< command id mask
inline constexpr std::uint32_t kMaxNodeId = 0x3F;       ///< 6-bit node id on 11-bit ids
inline constexpr std::uint32_t kBroadcastNodeId = 0x3F; ///< reserved by ODrive for broadcast
inline constexpr std::size_t kFrameLength = 8;          ///< length of every data-carrying frame [bytes]

/// Command ids (the low 5 bits of the arbitration id).
enum class Cmd : std::uint8_t {
  kGetVersion = 0x00,
  kHeartbeat = 0x01,
  kEstop = 0x02,
  kGetError = 0x03,
  kRxSdo = 0x04,
  kTxSdo = 0x05,
  kAddress = 0x06,
  kSetAxisState = 0x07,
  kGetEncoderEstimates = 0x09,
  kSetControllerMode = 0x0B,
  kSetInputPos = 0x0C,
  kSetInputVel = 0x0D,
  kSetInputTorque = 0x0E,
  kSetLimits = 0x0F,
  kSetTrajVelLimit = 0x11,
  kSetTrajAccelLimits = 0x12,
  kSetTrajInertia = 0x13,
  kGetIq = 0x14,
  kGetTemperature = 0x15,
  kReboot = 0x16,
  kGetBusVoltageCurrent = 0x17,
  kClearErrors = 0x18,
  kSetAbsolutePosition = 0x19,
  kSetPosGain = 0x1A,
  kSetVelGains = 0x1B,
  kGetTorques = 0x1C,
  kGetPowers = 0x1D,
  kEnterDfuMode = 0x1F,
};

/// Arbitration id of cmd on node (node masked to 6 bits).
constexpr std::uint32_t can_id(std::uint32_t node_id, Cmd cmd) noexcept {
  return ((node_id & kMaxNodeId) << kCmdBits) | static_cast<std::uint32_t>(cmd);
}
/// Node id of an 11-bit arbitration id.
constexpr std::uint32_t node_of(std::uint32_t id) noexcept { return (id >> kCmdBits) & kMaxNodeId; }
/// Command bits of an arbitration id.
constexpr std::uint8_t cmd_bits_of(std::uint32_t id) noexcept { return static_cast<std::uint8_t>(id & kCmdMask); }

/// The command with these 5 bits, if firmware 0.6 defines one (0x08, 0x0A, 0x10, 0x1E do not).
std::optional<Cmd> cmd_from_bits(std::uint8_t bits) noexcept;
/// Firmware name of a command ("Set_Input_Pos", ...).
std::string_view cmd_name(Cmd cmd) noexcept;
/// True for the Get_ commands a remote (RTR) frame may request.
bool is_requestable(Cmd cmd) noexcept;
/// True for the commands only an axis's master sends (Set_*, Estop, Clear_Errors, Reboot, RxSdo,
/// Enter_DFU_Mode): a data frame on one of them that we did not send means someone else commands
/// the axis. Address (0x06) goes both ways and is not one of them.
bool is_master_command(Cmd cmd) noexcept;

/// ODrive.Axis.AxisState (Heartbeat byte 4, Set_Axis_State).
enum class AxisState : std::uint8_t {
  kUndefined = 0,
  kIdle = 1,
  kStartupSequence = 2,
  kFullCalibrationSequence = 3,
  kMotorCalibration = 4,
  kEncoderIndexSearch = 6,
  kEncoderOffsetCalibration = 7,
  kClosedLoopControl = 8,
  kLockinSpin = 9,
  kEncoderDirFind = 10,
  kHoming = 11,
  kEncoderHallPolarityCalibration = 12,
  kEncoderHallPhaseCalibration = 13,
  kAnticoggingCalibration = 14,
};
/// Firmware name of a state ("CLOSED_LOOP_CONTROL"), "unknown" for other values.
std::string_view axis_state_name(std::uint32_t state) noexcept;

/// ODrive.Controller.ControlMode.
enum class ControlMode : std::uint32_t { kVoltage = 0, kTorque = 1, kVelocity = 2, kPosition = 3 };
/// ODrive.Controller.InputMode.
enum class InputMode : std::uint32_t {
  kInactive = 0,
  kPassthrough = 1,
  kVelRamp = 2,
  kPosFilter = 3,
  kMixChannels = 4,
  kTrapTraj = 5,
  kTorqueRamp = 6,
  kMirror = 7,
  kTuning = 8,
};

/// ODrive.ProcedureResult (Heartbeat byte 5).
enum class ProcedureResult : std::uint8_t {
  kSuccess = 0,
  kBusy = 1,
  kCancelled = 2,
  kDisarmed = 3,
  kNoResponse = 4,
  kInvalidState = 13,
};

/// ODrive.Error bits of firmware 0.6 (Heartbeat Axis_Error, Get_Error Active_Errors/Disarm_Reason).
enum class ErrorBit : std::uint32_t {
  kInitializing = 0x00000001,
  kSystemLevel = 0x00000002,
  kTimingError = 0x00000004,
  kMissingEstimate = 0x00000008,
  kBadConfig = 0x00000010,
  kDrvFault = 0x00000020,
  kMissingInput = 0x00000040,
  kDcBusOverVoltage = 0x00000100,
  kDcBusUnderVoltage = 0x00000200,
  kDcBusOverCurrent = 0x00000400,
  kDcBusOverRegenCurrent = 0x00000800,
  kCurrentLimitViolation = 0x00001000,
  kMotorOverTemp = 0x00002000,
  kInverterOverTemp = 0x00004000,
  kVelocityLimitViolation = 0x00008000,
  kPositionLimitViolation = 0x00010000,
  kWatchdogTimerExpired = 0x01000000,
  kEstopRequested = 0x02000000,
  kSpinoutDetected = 0x04000000,
  kBrakeResistorDisarmed = 0x08000000,
  kThermistorDisconnected = 0x10000000,
  kCalibrationError = 0x40000000,
};
/// The mask value of one error bit.
constexpr std::uint32_t bit(ErrorBit e) noexcept { return static_cast<std::uint32_t>(e); }
/// Name of a single error bit ("WATCHDOG_TIMER_EXPIRED"); "unknown" for any other value.
std::string_view error_bit_name(std::uint32_t single_bit) noexcept;

// --- messages, one struct per layout; kCmd is the command id, kMinLength the shortest data
// frame the firmware accepts for it (it reads fixed offsets and ignores trailing bytes).

/// A remote (RTR) or empty data frame on a Get_ id: "send me this message".
struct Request {
  Cmd cmd = Cmd::kHeartbeat;  ///< the message asked for
  friend bool operator==(const Request&, const Request&) = default;
};

/// Get_Version (drive -> host).
struct Version {
  static constexpr Cmd kCmd = Cmd::kGetVersion;
  static constexpr std::size_t kMinLength = 8;
  std::uint8_t protocol_version = 0, hw_major = 0, hw_minor = 0, hw_variant = 0;
  std::uint8_t fw_major = 0, fw_minor = 0, fw_revision = 0, fw_unreleased = 0;
  friend bool operator==(const Version&, const Version&) = default;
};

/// Heartbeat (drive -> host, cyclic): 0.6 layout u32 | u8 | u8 | bit 48.
struct Heartbeat {
  static constexpr Cmd kCmd = Cmd::kHeartbeat;
  static constexpr std::size_t kMinLength = 7;
  std::uint32_t axis_error = 0;       ///< ErrorBit mask (active errors | disarm reason)
  std::uint8_t axis_state = 0;        ///< AxisState value
  std::uint8_t procedure_result = 0;  ///< ProcedureResult value
  bool trajectory_done = false;       ///< byte 6 bit 0
  friend bool operator==(const Heartbeat&, const Heartbeat&) = default;
};

/// Estop (host -> drive): no data.
struct Estop {
  static constexpr Cmd kCmd = Cmd::kEstop;
  static constexpr std::size_t kMinLength = 0;
  friend bool operator==(const Estop&, const Estop&) = default;
};

/// Get_Error (drive -> host).
struct ErrorStatus {
  static constexpr Cmd kCmd = Cmd::kGetError;
  static constexpr std::size_t kMinLength = 8;
  std::uint32_t active_errors = 0;  ///< ErrorBit mask
  std::uint32_t disarm_reason = 0;  ///< ErrorBit mask of what disarmed the axis last
  friend bool operator==(const ErrorStatus&, const ErrorStatus&) = default;
};

/// Set_Axis_State (host -> drive).
struct SetAxisState {
  static constexpr Cmd kCmd = Cmd::kSetAxisState;
  static constexpr std::size_t kMinLength = 4;
  std::uint32_t requested_state = 0;  ///< AxisState value
  friend bool operator==(const SetAxisState&, const SetAxisState&) = default;
};

/// Get_Encoder_Estimates (drive -> host, cyclic).
struct EncoderEstimates {
  static constexpr Cmd kCmd = Cmd::kGetEncoderEstimates;
  static constexpr std::size_t kMinLength = 8;
  float pos_turns = 0.0F;    ///< [turn] motor side
  float vel_turns_s = 0.0F;  ///< [turn/s] motor side
  friend bool operator==(const EncoderEstimates&, const EncoderEstimates&) = default;
};

/// Set_Controller_Mode (host -> drive).
struct SetControllerMode {
  static constexpr Cmd kCmd = Cmd::kSetControllerMode;
  static constexpr std::size_t kMinLength = 8;
  std::uint32_t control_mode = 0;  ///< ControlMode value
  std::uint32_t input_mode = 0;    ///< InputMode value
  friend bool operator==(const SetControllerMode&, const SetControllerMode&) = default;
};

/// Set_Input_Pos (host -> drive): f32 position, then the two feedforwards as int16 x 0.001.
struct SetInputPos {
  static constexpr Cmd kCmd = Cmd::kSetInputPos;
  static constexpr std::size_t kMinLength = 8;
  float input_pos_turns = 0.0F;  ///< [turn]
  float vel_ff_turns_s = 0.0F;   ///< [turn/s], resolution 0.001, range +-32.767
  float torque_ff_nm = 0.0F;     ///< [N m] motor side, resolution 0.001, range +-32.767
  friend bool operator==(const SetInputPos&, const SetInputPos&) = default;
};

/// Set_Input_Vel (host -> drive).
struct SetInputVel {
  static constexpr Cmd kCmd = Cmd::kSetInputVel;
  static constexpr std::size_t kMinLength = 8;
  float input_vel_turns_s = 0.0F;  ///< [turn/s]
  float torque_ff_nm = 0.0F;       ///< [N m]
  friend bool operator==(const SetInputVel&, const SetInputVel&) = default;
};

/// Set_Input_Torque (host -> drive).
struct SetInputTorque {
  static constexpr Cmd kCmd = Cmd::kSetInputTorque;
  static constexpr std::size_t kMinLength = 4;
  float input_torque_nm = 0.0F;  ///< [N m] motor side
  friend bool operator==(const SetInputTorque&, const SetInputTorque&) = default;
};

/// Set_Limits (host -> drive).
struct SetLimits {
  static constexpr Cmd kCmd = Cmd::kSetLimits;
  static constexpr std::size_t kMinLength = 8;
  float velocity_limit_turns_s = 0.0F;  ///< [turn/s]
  float current_limit_a = 0.0F;         ///< [A]
  friend bool operator==(const SetLimits&, const SetLimits&) = default;
};

/// Get_Iq (drive -> host).
struct Iq {
  static constexpr Cmd kCmd = Cmd::kGetIq;
  static constexpr std::size_t kMinLength = 8;
  float setpoint_a = 0.0F;  ///< [A]
  float measured_a = 0.0F;  ///< [A]
  friend bool operator==(const Iq&, const Iq&) = default;
};

/// Get_Temperature (drive -> host).
struct Temperature {
  static constexpr Cmd kCmd = Cmd::kGetTemperature;
  static constexpr std::size_t kMinLength = 8;
  float fet_c = 0.0F;    ///< [deg C] power stage
  float motor_c = 0.0F;  ///< [deg C] motor thermistor (NaN/0 without one)
  friend bool operator==(const Temperature&, const Temperature&) = default;
};

/// Reboot (host -> drive): 0.6 adds an action byte (0 reboot, 1 save configuration, 2 erase
/// configuration); an empty frame is a plain reboot.
struct Reboot {
  static constexpr Cmd kCmd = Cmd::kReboot;
  static constexpr std::size_t kMinLength = 0;
  std::uint8_t action = 0;
  friend bool operator==(const Reboot&, const Reboot&) = default;
};

/// Get_Bus_Voltage_Current (drive -> host).
struct BusVoltageCurrent {
  static constexpr Cmd kCmd = Cmd::kGetBusVoltageCurrent;
  static constexpr std::size_t kMinLength = 8;
  float voltage_v = 0.0F;  ///< [V]
  float current_a = 0.0F;  ///< [A]
  friend bool operator==(const BusVoltageCurrent&, const BusVoltageCurrent&) = default;
};

/// Clear_Errors (host -> drive): 0.6 adds an identify byte (1 = blink the LED); an empty frame
/// clears without identifying.
struct ClearErrors {
  static constexpr Cmd kCmd = Cmd::kClearErrors;
  static constexpr std::size_t kMinLength = 0;
  std::uint8_t identify = 0;
  friend bool operator==(const ClearErrors&, const ClearErrors&) = default;
};

/// Set_Absolute_Position (host -> drive).
struct SetAbsolutePosition {
  static constexpr Cmd kCmd = Cmd::kSetAbsolutePosition;
  static constexpr std::size_t kMinLength = 4;
  float position_turns = 0.0F;  ///< [turn] the present position becomes this
  friend bool operator==(const SetAbsolutePosition&, const SetAbsolutePosition&) = default;
};

/// Set_Pos_Gain (host -> drive).
struct SetPosGain {
  static constexpr Cmd kCmd = Cmd::kSetPosGain;
  static constexpr std::size_t kMinLength = 4;
  float pos_gain = 0.0F;  ///< [(turn/s)/turn]
  friend bool operator==(const SetPosGain&, const SetPosGain&) = default;
};

/// Set_Vel_Gains (host -> drive).
struct SetVelGains {
  static constexpr Cmd kCmd = Cmd::kSetVelGains;
  static constexpr std::size_t kMinLength = 8;
  float vel_gain = 0.0F;             ///< [N m/(turn/s)]
  float vel_integrator_gain = 0.0F;  ///< [N m/turn]
  friend bool operator==(const SetVelGains&, const SetVelGains&) = default;
};

/// Get_Torques (drive -> host).
struct Torques {
  static constexpr Cmd kCmd = Cmd::kGetTorques;
  static constexpr std::size_t kMinLength = 8;
  float target_nm = 0.0F;    ///< [N m] motor side, what the controller asks for
  float estimate_nm = 0.0F;  ///< [N m] motor side, from the measured current
  friend bool operator==(const Torques&, const Torques&) = default;
};

/// Get_Powers (drive -> host).
struct Powers {
  static constexpr Cmd kCmd = Cmd::kGetPowers;
  static constexpr std::size_t kMinLength = 8;
  float electrical_w = 0.0F;  ///< [W]
  float mechanical_w = 0.0F;  ///< [W]
  friend bool operator==(const Powers&, const Powers&) = default;
};

/// RxSdo opcodes (byte 0 of RxSdo).
enum class SdoOpcode : std::uint8_t { kRead = 0, kWrite = 1 };

/// Size of the value field of RxSdo/TxSdo that this codec carries [bytes] (float32, uint32, bool).
inline constexpr std::size_t kSdoValueBytes = 4;

/// RxSdo (host -> drive): read or write one endpoint of the firmware's flat_endpoints.json by its
/// id. Layout (ODriveResources examples/can_param_access.py, struct '<BHB' + value): 0: opcode
/// u8, 1: endpoint id u16, 3: reserved u8, 4..: the value in the endpoint's own type. A read
/// carries no value (4 bytes on the wire).
struct RxSdo {
  static constexpr Cmd kCmd = Cmd::kRxSdo;
  static constexpr std::size_t kMinLength = 4;
  std::uint8_t opcode = 0;                             ///< SdoOpcode value
  std::uint16_t endpoint_id = 0;                       ///< id in flat_endpoints.json
  std::uint8_t reserved = 0;                           ///< sent as 0
  std::array<std::uint8_t, kSdoValueBytes> value{};    ///< little-endian value bytes
  std::uint8_t value_length = 0;                       ///< value bytes on the wire (0..4)
  friend bool operator==(const RxSdo&, const RxSdo&) = default;
};

/// TxSdo (drive -> host): the answer to an RxSdo read (and, from firmware 0.6.11 on, the
/// confirmation of a write), same layout: 0: reserved u8, 1: endpoint id u16, 3: reserved u8,
/// 4..: value.
struct TxSdo {
  static constexpr Cmd kCmd = Cmd::kTxSdo;
  static constexpr std::size_t kMinLength = 4;
  std::uint8_t reserved0 = 0;
  std::uint16_t endpoint_id = 0;                       ///< id in flat_endpoints.json
  std::uint8_t reserved1 = 0;
  std::array<std::uint8_t, kSdoValueBytes> value{};    ///< little-endian value bytes
  std::uint8_t value_length = 0;                       ///< value bytes on the wire (0..4)
  friend bool operator==(const TxSdo&, const TxSdo&) = default;
};

/// RxSdo reading endpoint_id.
RxSdo sdo_read(std::uint16_t endpoint_id) noexcept;
/// RxSdo writing a float32 endpoint (value_length 4).
RxSdo sdo_write_float(std::uint16_t endpoint_id, float value) noexcept;
/// RxSdo writing a bool endpoint (one byte, 0 or 1).
RxSdo sdo_write_bool(std::uint16_t endpoint_id, bool value) noexcept;
/// The value bytes read as float32 (little-endian).
float sdo_float(const std::array<std::uint8_t, kSdoValueBytes>& value) noexcept;
/// The value bytes read as uint32 (little-endian); a bool endpoint is byte 0.
std::uint32_t sdo_u32(const std::array<std::uint8_t, kSdoValueBytes>& value) noexcept;

/// A firmware version as Get_Version reports it (bytes 4..6).
struct FirmwareVersion {
  std::uint8_t major = 0, minor = 0, revision = 0;
  friend auto operator<=>(const FirmwareVersion&, const FirmwareVersion&) = default;
};
/// A hardware version as Get_Version reports it (bytes 1..3: product line, version, variant), and
/// as flat_endpoints.json spells it ("6.2.0").
struct HardwareVersion {
  std::uint8_t product_line = 0, version = 0, variant = 0;
  friend bool operator==(const HardwareVersion&, const HardwareVersion&) = default;
};
/// Firmware version of a Get_Version reply.
constexpr FirmwareVersion firmware_of(const Version& v) noexcept { return {v.fw_major, v.fw_minor, v.fw_revision}; }
/// Hardware version of a Get_Version reply.
constexpr HardwareVersion hardware_of(const Version& v) noexcept { return {v.hw_major, v.hw_minor, v.hw_variant}; }
/// "0.6.10".
std::string to_string(const FirmwareVersion& v);
/// "6.2.0".
std::string to_string(const HardwareVersion& v);

/// First firmware that confirms RxSdo writes with a TxSdo (ODriveResources
/// examples/can_param_access.py: "On firmware 0.6.11 or newer, the ODrive sends a confirmation").
inline constexpr FirmwareVersion kFirstFirmwareConfirmingWrites{0, 6, 11};

/// The endpoint ids the daemon reads and writes (the axis watchdog, the controller gains) in one
/// firmware build's flat_endpoints.json. Ids change between firmware versions (and may between
/// boards), so they travel with the version they come from, and set-up refuses a drive that
/// reports another one.
struct EndpointIds {
  /// Version the ids come from. Default: the flat_endpoints.json of firmware 0.6.10, hardware
  /// 6.2.0 (crc 40541), as stored in github.com/SlimeVR/SlimeVR-Testing-Gyro (commit d399a03c).
  FirmwareVersion firmware{0, 6, 10};
  HardwareVersion hardware{6, 2, 0};
  std::uint16_t watchdog_timeout_id = 200;  ///< axis0.config.watchdog_timeout (float32 [s])
  std::uint16_t enable_watchdog_id = 201;   ///< axis0.config.enable_watchdog (bool)
  std::uint16_t pos_gain_id = 384;             ///< axis0.controller.config.pos_gain (float32)
  std::uint16_t vel_gain_id = 385;             ///< axis0.controller.config.vel_gain (float32)
  std::uint16_t vel_integrator_gain_id = 386;  ///< axis0.controller.config.vel_integrator_gain (float32)
  friend bool operator==(const EndpointIds&, const EndpointIds&) = default;
};

/// Every message decode() understands.
using Message = std::variant<Request, Version, Heartbeat, Estop, ErrorStatus, SetAxisState, EncoderEstimates,
                             SetControllerMode, SetInputPos, SetInputVel, SetInputTorque, SetLimits, Iq,
                             Temperature, Reboot, BusVoltageCurrent, ClearErrors, SetAbsolutePosition, SetPosGain,
                             SetVelGains, Torques, Powers, RxSdo, TxSdo>;

/// A decoded frame: who it is for/from and what it says.
struct Decoded {
  std::uint32_t node_id = 0;
  Message message{};
};

/// Why decode() refused a frame (counted by callers that care).
enum class DecodeError : std::uint8_t {
  kNotCanSimple,    ///< extended id or CAN FD frame (we speak 11-bit classic CANSimple)
  kUnknownCommand,  ///< command bits 0x08, 0x0A, 0x10, 0x1E
  kUnsupported,     ///< a defined command we do not decode (Address, DFU, trajectory limits)
  kBadLength,       ///< data frame shorter than the layout
  kBadRequest,      ///< remote frame on a command that cannot be requested
};

/// Decode a frame; nullopt (with the reason in *why, when given) for anything else.
std::optional<Decoded> decode(const can::Frame& frame, DecodeError* why = nullptr) noexcept;

/// Encode a message to node (classic, standard id; 8 data bytes, or 0/1 for Estop, Reboot and
/// Clear_Errors as the firmware's DBC sizes them). Floats are packed bit for bit (NaN included);
/// the int16 feedforwards of Set_Input_Pos round half away from zero and saturate at +-32.767.
void encode(std::uint32_t node_id, const Message& message, can::Frame& frame) noexcept;

/// A remote frame asking node for cmd (DLC 8, as ODrive's tools send it).
can::Frame request(std::uint32_t node_id, Cmd cmd) noexcept;

/// Set_Input_Pos feedforward code: round(value / 0.001) half away from zero, saturated to int16;
/// NaN gives 0. saturated (when given) says whether the value was out of range or NaN.
std::int16_t scaled_i16(float value, bool* saturated = nullptr) noexcept;

/// The command a message encodes to.
Cmd cmd_of(const Message& message) noexcept;

}  // namespace servoloop::drivers::odrive
