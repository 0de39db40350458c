#pragma once
// Cia402Drive: the host side of one CiA 402 servo drive over CANopen behind the Drive interface.
// Each cycle it writes its RPDOs (controlword + target in the configured cyclic synchronous mode);
// the control loop sends one SYNC after all RPDOs of a bus (canopen::encode_sync), on which the
// drive latches the targets and answers with its TPDOs (statusword and actual values), which
// handle() decodes, along with the node's heartbeat and EMCY. Everything used in the cycle is
// noexcept and allocation-free; setup_cia402_node() configures the node over SDO beforehand, the
// drive's own stop included: it consumes the master's heartbeat (1016h) and, when that stops,
// carries out its abort connection option (6007h), by default a quick stop.
#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <string_view>
#include <vector>

#include "servoloop/can/bus.hpp"
#include "servoloop/can/frame.hpp"
#include "servoloop/drivers/canopen_codec.hpp"
#include "servoloop/drivers/canopen_master.hpp"
#include "servoloop/drivers/canopen_sdo_client.hpp"
#include "servoloop/drivers/cia402_codec.hpp"
#include "servoloop/drivers/drive.hpp"
#include "servoloop/drivers/protocols.hpp"

namespace servoloop::drivers {

/// Fixed parameters of one CiA 402 drive.
struct Cia402DriveParams {
  std::uint8_t node_id = 1;                                 ///< CANopen node id 1..127
  cia402::Mode mode = cia402::Mode::kCyclicSyncPosition;    ///< cyclic synchronous mode (6060h)
  cia402::Scaling scaling{};                                ///< SI <-> drive units
  std::vector<canopen::PdoConfig> rpdos{};                  ///< empty: default_rpdos(mode)
  std::vector<canopen::PdoConfig> tpdos{};                  ///< empty: default_tpdos()
  std::uint16_t heartbeat_ms = 100;                         ///< producer time set on the node (1017h) [ms], 0 = none
  std::int64_t heartbeat_timeout_ns = 0;                    ///< consumer timeout [ns]; 0 = 3 heartbeat periods
  /// Node id of the master's heartbeat the drive consumes (1016h:01 bits 16..23), 1..127, not node_id.
  std::uint8_t master_node_id = 127;
  /// How long the drive waits for the master's heartbeat before it acts (1016h:01 bits 0..15) [ms];
  /// 0 = leave 1016h alone (set_up then reports the drive's own stop as not confirmed).
  std::uint16_t consumer_timeout_ms = 50;
  /// What the drive does when the master's heartbeat stops (6007h, CiA 402): 0 nothing, 1 fault,
  /// 2 disable voltage (coast), 3 quick stop (brake on 6085h, then per 605Ah). 3 brings the joint to rest.
  std::int16_t abort_connection_option = 3;
};

/// Abort connection option codes (6007h) of CiA 402.
namespace abort_option {
inline constexpr std::int16_t kNoAction = 0;        ///< no action
inline constexpr std::int16_t kFault = 1;           ///< fault signal (Fault reaction active, then Fault)
inline constexpr std::int16_t kDisableVoltage = 2;  ///< disable voltage command (Switch on disabled)
inline constexpr std::int16_t kQuickStop = 3;       ///< quick stop command (Quick stop active)
}  // namespace abort_option
/// "no action", "fault", "disable voltage", "quick stop", or "manufacturer-specific".
std::string_view abort_option_name(std::int16_t code) noexcept;

/// RPDO1 = controlword 6040h + the mode's target (607Ah, 60FFh or 6071h).
std::vector<canopen::PdoConfig> default_rpdos(cia402::Mode mode);
/// default_rpdos(mode), and for CSP an RPDO2 of velocity offset 60B1h + torque offset 60B2h, for
/// CSV one of 60B2h: the host's feedforward reaches the drive's cascade.
std::vector<canopen::PdoConfig> feedforward_rpdos(cia402::Mode mode);
/// TPDO1 = statusword 6041h + position actual 6064h; TPDO2 = velocity actual 606Ch + torque actual 6077h.
std::vector<canopen::PdoConfig> default_tpdos();

/// Diagnostics counters (read outside the loop).
struct Cia402DriveCounters {
  std::uint64_t tpdos = 0;         ///< TPDOs decoded
  std::uint64_t heartbeats = 0;    ///< heartbeats (and boot-ups) received
  std::uint64_t boot_ups = 0;      ///< boot-up messages (the node restarted)
  std::uint64_t emcys = 0;         ///< EMCY messages received
  std::uint64_t malformed = 0;     ///< frames on our COB-IDs that could not be decoded
  std::uint64_t rpdos = 0;         ///< RPDOs encoded
  std::uint64_t non_finite_commands = 0;  ///< commands with NaN/inf in a field used, sent as "hold"
  std::uint64_t undefined_states = 0;     ///< statuswords with a bit pattern the profile leaves undefined
  /// Frames on ids only this drive's master sends (our RPDOs, NMT to our node or to all): someone
  /// else commands the drive.
  std::uint64_t foreign = 0;
};

class Cia402Drive final : public Drive {
 public:
  /// Throws ConfigError naming the bad field (node id, scaling, PDO mappings, missing
  /// controlword/statusword/target mapping).
  explicit Cia402Drive(const Cia402DriveParams& params);

  /// Name of the protocol (drivers::protocols() row, `joints.<name>.protocol`).
  static constexpr std::string_view kProtocol = cia402::kProtocolName;
  std::string_view protocol() const noexcept override { return kProtocol; }
  std::uint32_t node_id() const noexcept override { return params_.node_id; }
  /// TPDOs, heartbeat and EMCY of our node are kFeedback; our RPDOs and NMT commands to our node
  /// or to all nodes are kForeign (only our master sends them, and a bus does not return our own
  /// frames); everything else (SDO requests of other tools included) is kNotMine.
  FrameResult handle(const can::Frame& frame) noexcept override;
  /// error_code is the CiA 301 error register: the last EMCY's register, with bit 0 (generic
  /// error) also set while the statusword shows Fault or Fault reaction active.
  const JointState& state() const noexcept override { return state_; }
  std::uint64_t feedback_count() const noexcept override { return counters_.tpdos; }

  /// RPDOs with the controlword one step toward Operation Enabled (fault reset included) and a
  /// target that holds the joint (CSP: the actual position; CSV/CST: zero).
  std::size_t encode_enable(std::span<can::Frame> out) noexcept override;
  /// RPDOs with the controlword one step toward Switch on disabled and a holding target.
  std::size_t encode_disable(std::span<can::Frame> out) noexcept override;
  /// RPDOs with the command's target (CSP: position + velocity/torque offsets if mapped; CSV:
  /// velocity + torque offset; CST: torque); the controlword keeps stepping toward Operation
  /// Enabled but never resets a fault (that is encode_enable's decision). Until the drive is in
  /// Operation Enabled, or when a used field is NaN/inf, the target holds instead.
  std::size_t encode_command(const JointCommand& cmd, std::span<can::Frame> out) noexcept override;
  std::size_t max_frames_per_call() const noexcept override { return params_.rpdos.size(); }
  /// The mode of operation (CSP: position, CSV: velocity, CST: torque).
  CommandMode command_mode() const noexcept override;
  /// RPDOs with the CiA 402 "Quick stop" controlword (0x0002: bit 1 set, bit 2 clear) and a holding
  /// target; latched at the next SYNC. From Operation Enabled the drive brakes on its quick stop
  /// deceleration (6085h) and then follows 605Ah (by default: Switch on disabled).
  std::size_t encode_quick_stop(std::span<can::Frame> out) noexcept override;

  /// What the drive says: Operation Enabled = kEnabled; Fault or Fault reaction active = kFault;
  /// the other states = kDisabled; kDisabled too once its heartbeat left Operational after having
  /// been there (it rebooted or was stopped), until a TPDO of the operational node comes;
  /// kUnknown before any statusword.
  PowerState power_state() const noexcept override;

  /// State the last statusword showed (nullopt before one arrived or if undefined).
  std::optional<cia402::State> drive_state() const noexcept { return drive_state_; }
  /// True while the drive reports Operation Enabled.
  bool ready() const noexcept override { return drive_state_ == cia402::State::kOperationEnabled; }
  std::uint16_t statusword() const noexcept { return statusword_; }
  /// Controlword sent last.
  std::uint16_t controlword() const noexcept { return controlword_; }
  /// NMT state of the last heartbeat (nullopt before one arrived).
  std::optional<canopen::NmtState> nmt_state() const noexcept { return nmt_state_; }
  /// True when a heartbeat was seen and none came for longer than the consumer timeout before
  /// now_ns [ns, the clock of Frame::timestamp_ns: CLOCK_REALTIME on SocketCAN, hub time on VirtualBus].
  bool heartbeat_expired(std::int64_t now_ns) const noexcept;
  /// The last EMCY received (nullopt before any).
  const std::optional<canopen::Emcy>& last_emcy() const noexcept { return last_emcy_; }
  const Cia402DriveParams& params() const noexcept { return params_; }
  /// One position increment (608Fh) on the joint side.
  double position_resolution_rad() const noexcept override;
  std::vector<can::PlannedFrame> planned_frames() const override;
  const Cia402DriveCounters& counters() const noexcept { return counters_; }

 private:
  struct Targets {
    std::int32_t position = 0;         // 607Ah [increments]
    std::int32_t velocity = 0;         // 60FFh [velocity units]
    std::int16_t torque = 0;           // 6071h [per mille]
    std::int32_t velocity_offset = 0;  // 60B1h [velocity units]
    std::int16_t torque_offset = 0;    // 60B2h [per mille]
  };
  FrameResult handle_tpdo(std::size_t i, const can::Frame& frame) noexcept;
  void apply(std::uint16_t index, std::uint32_t raw, std::uint8_t bits) noexcept;
  Targets hold_targets() const noexcept;
  std::size_t write_rpdos(std::uint16_t controlword, const Targets& t, std::span<can::Frame> out) noexcept;
  void update_error_code() noexcept;

  Cia402DriveParams params_;
  JointState state_{};
  std::int32_t position_actual_ = 0;  // increments, for the CSP holding target
  std::uint16_t statusword_ = 0;
  std::uint16_t controlword_ = 0;
  std::optional<cia402::State> drive_state_{};
  std::optional<canopen::NmtState> nmt_state_{};
  bool was_operational_ = false;   // a heartbeat showed Operational at some time
  bool left_operational_ = false;  // ... and a later one showed boot-up, pre-operational or stopped
  std::int64_t last_heartbeat_ns_ = -1;
  std::int64_t heartbeat_timeout_ns_ = 0;
  std::uint8_t emcy_register_ = 0;
  std::optional<canopen::Emcy> last_emcy_{};
  Cia402DriveCounters counters_{};
};

/// Read the node's scaling from its object dictionary (608Fh, 6091h, 6076h); the velocity unit
/// cannot be read (it is the profile's increments per second unless the drive documents otherwise).
cia402::Scaling read_scaling(canopen::SdoClient& sdo, cia402::VelocityUnit unit = cia402::VelocityUnit::kIncrementsPerSecond);

/// Configure a node for `drive` over SDO and start it: NMT enter pre-operational, heartbeat
/// producer time (1017h), the drive's own stop (consumer heartbeat 1016h:01 = master node id and
/// consumer timeout, abort connection option 6007h, both read back), every RPDO and TPDO of the
/// drive's params, the mode of operation (6060h, checked in 6061h), then NMT start. Returns
/// whether the drive's own stop is confirmed (not when the drive aborts the 1016h/6007h
/// transfers: it then says which object and abort code; or when a read-back differs). Throws
/// ConfigError / ProtocolError / TimeoutError naming the node and object for everything else.
WatchdogCheck setup_cia402_node(can::Bus& bus, canopen::SdoClient& sdo, const Cia402Drive& drive);

/// Write and read back the drive's consumer heartbeat (1016h:01) and abort connection option
/// (6007h) over SDO (part of setup_cia402_node; the node must be pre-operational or operational).
/// SDO aborts and mismatches are reported in the result; timeouts throw TimeoutError.
WatchdogCheck configure_connection_monitoring(canopen::SdoClient& sdo, const Cia402Drive& drive);

}  // namespace servoloop::drivers
