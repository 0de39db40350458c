#pragma once
// SimulatedCia402Drive: a CANopen CiA 402 servo drive around a DcMotor plant. It has an object
// dictionary (share/eds/servoloop-sim-cia402.eds describes it), an SDO server (expedited and
// segmented, standard abort codes), NMT states with boot-up and a heartbeat producer, RPDOs and
// TPDOs mapped from the dictionary (synchronous ones latch / transmit on SYNC), the CiA 402 state
// machine, the CSP / CSV / CST control (position P -> velocity PI cascade with anti-windup), the quick stop (ramp on 6085h, then per 605Ah), EMCY
// on faults (following error, a fault commanded through 2000h) and EMCY "error reset" on fault
// reset, and a heartbeat consumer (1016h) that reacts to its producer's silence per 6007h the way
// drive firmware on CANopenNode does (docs/protocols/cia402.md, "The drive's own stop").
// handle() and step() are noexcept and allocation-free.
#include <array>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "servoloop/can/frame.hpp"
#include "servoloop/drivers/canopen_codec.hpp"
#include "servoloop/drivers/cia402_codec.hpp"
#include "servoloop/sim/dc_motor.hpp"
#include "servoloop/sim/simulated_drive.hpp"

namespace servoloop::sim {

/// Vendor object 2000h:00 (UNSIGNED16, rw): writing a non-zero error code makes the drive
/// fault with an EMCY carrying that code (fault injection for tests).
inline constexpr std::uint16_t kCia402InjectFaultIndex = 0x2000;
/// Vendor object 2001h:00 (VISIBLE_STRING, rw, up to 32 bytes): a user label (segmented SDO).
inline constexpr std::uint16_t kCia402UserLabelIndex = 0x2001;
/// EMCY codes the simulated drive raises.
inline constexpr std::uint16_t kEmcyFollowingError = 0x8611;  ///< CiA 402: following error
inline constexpr std::uint16_t kEmcyRpdoTimeout = 0x8250;     ///< CiA 301: RPDO timeout
inline constexpr std::uint16_t kEmcyPdoLength = 0x8210;       ///< CiA 301: PDO not processed, length error

/// Drive-side configuration: the dictionary's initial values and the drive's control gains.
struct SimulatedCia402DriveParams {
  std::uint8_t node_id = 1;                       ///< 1..127
  std::uint32_t encoder_increments = 65536;       ///< 608Fh:01 increments per 608Fh:02 = 1 motor revolution
  std::uint32_t gear_motor_revs = 1;              ///< 6091h:01 motor revolutions ...
  std::uint32_t gear_shaft_revs = 1;              ///< 6091h:02 ... per shaft revolutions
  std::uint32_t rated_torque_mnm = 1000;          ///< 6076h motor rated torque [mN m]
  std::uint16_t max_torque_per_mille = 3000;      ///< 6072h [per mille of rated torque]
  std::uint16_t heartbeat_ms = 100;               ///< 1017h producer time [ms], 0 = no heartbeat
  std::uint32_t following_error_window = 16384;   ///< 6065h [increments], 0xFFFFFFFF = off
  std::uint16_t following_error_timeout_ms = 50;  ///< 6066h [ms]
  /// Non-standard: fault when no RPDO came this long in Operation enabled; 0 = never (default, as
  /// drive firmware with default settings: its protection is the consumer heartbeat 1016h).
  std::int64_t command_timeout_ns = 0;
  std::uint8_t heartbeat_consumers = 2;           ///< 1016h entries (1016h:00), 0..4; 0 = no 1016h (a drive without a consumer)
  std::int16_t abort_connection_option = 1;       ///< 6007h default (CiA 402: 1 = fault signal)
  std::int16_t quick_stop_option = 2;             ///< 605Ah default (CiA 402: 2 = quick stop ramp, then Switch on disabled)
  std::uint32_t quick_stop_deceleration = 655360; ///< 6085h [increments/s^2], motor side (10 rev/s^2 at 65536/rev)
  // The control cascade of a servo drive, joint side, structured as Beckhoff's AX5000 (IDNs
  // S-0-0104 position loop Kv factor, S-0-0100 velocity loop gain, S-0-0101 velocity loop integral
  // action time): CSP runs position P -> velocity PI, CSV the velocity PI, within 6072h. Real
  // drives set these per motor; the defaults suit the simulator's default plant (docs/simulator.md).
  double position_gain_per_s = 20.0;              ///< CSP position loop gain [1/s]: velocity command per position error
  double kv_nm_s_per_rad = 0.5;                   ///< velocity loop proportional gain [N m s/rad] (CSP, CSV, quick stop)
  double velocity_integral_time_s = 0.04;         ///< velocity loop integral action time Tn [s]; 0 = proportional only
};

/// Throws ConfigError naming the bad field.
void validate(const SimulatedCia402DriveParams& params);

/// What the drive has seen and done.
struct SimulatedCia402DriveCounters {
  std::uint64_t rx_frames = 0;     ///< frames addressed to this node (or broadcast and acted on)
  std::uint64_t tx_frames = 0;     ///< frames produced
  std::uint64_t tx_dropped = 0;    ///< frames produced with no room in the caller's output span
  std::uint64_t malformed = 0;     ///< frames on our COB-IDs that could not be decoded
  std::uint64_t nmt = 0;           ///< NMT commands acted on
  std::uint64_t sdo_requests = 0;  ///< SDO requests served
  std::uint64_t sdo_aborts = 0;    ///< SDO aborts sent
  std::uint64_t syncs = 0;         ///< SYNCs received while Operational
  std::uint64_t rpdos = 0;         ///< RPDOs accepted
  std::uint64_t tpdos = 0;         ///< TPDOs sent
  std::uint64_t heartbeats = 0;    ///< heartbeats and boot-ups sent
  std::uint64_t emcys = 0;         ///< EMCYs sent
  std::uint64_t faults = 0;        ///< faults raised
  std::uint64_t timeouts = 0;      ///< command timeouts and heartbeat consumer timeouts
  std::uint64_t consumed_heartbeats = 0;  ///< heartbeats (and boot-ups) of the producers 1016h monitors
};

/// What one 1016h entry of the heartbeat consumer is doing.
enum class HeartbeatConsumerState : std::uint8_t {
  kOff,       ///< node id 0 or time 0: monitors nothing
  kWaiting,   ///< configured, no heartbeat from its producer yet (or since a boot-up): no timeout
  kActive,    ///< heartbeats arrive; a silence of the consumer time is a timeout
  kTimedOut,  ///< the producer fell silent; its next heartbeat makes the entry active again
};

class SimulatedCia402Drive final : public SimulatedDrive {
 public:
  /// The plant starts at rest at position_rad (joint side). Throws ConfigError for bad params.
  SimulatedCia402Drive(const SimulatedCia402DriveParams& params, const DcMotorParams& motor, double position_rad = 0.0);

  std::string_view protocol() const noexcept override { return drivers::cia402::kProtocolName; }
  std::uint32_t node_id() const noexcept override { return params_.node_id; }
  SimHandleResult handle(const can::Frame& frame, std::int64_t now_ns, std::span<can::Frame> out) noexcept override;
  /// The first call sends the boot-up message.
  std::size_t step(double dt_s, std::int64_t now_ns, std::span<can::Frame> out) noexcept override;
  bool enabled() const noexcept override { return state_ == drivers::cia402::State::kOperationEnabled; }
  bool timed_out() const noexcept override { return timed_out_; }
  double position_rad() const noexcept override { return plant_.state().position_rad; }
  double velocity_rad_s() const noexcept override { return plant_.state().velocity_rad_s; }
  double torque_nm() const noexcept override { return plant_.state().torque_nm; }
  std::string counters_json() const override;

  drivers::cia402::State drive_state() const noexcept { return state_; }
  drivers::canopen::NmtState nmt_state() const noexcept { return nmt_; }
  std::uint16_t statusword() const noexcept;
  /// A dictionary value (raw, zero-extended) or nullopt when index:sub does not exist / is a string.
  std::optional<std::uint32_t> object(std::uint16_t index, std::uint8_t subindex) const noexcept;
  /// Entries (index:sub pairs) in the dictionary, strings included.
  std::size_t object_count() const noexcept { return od_.size(); }
  /// The drive's scaling as its dictionary describes it (for tests and the SI state).
  const drivers::cia402::Scaling& scaling() const noexcept { return scaling_; }
  const SimulatedCia402DriveParams& params() const noexcept { return params_; }
  const DcMotor& plant() const noexcept { return plant_; }
  DcMotor& plant() noexcept { return plant_; }
  const SimulatedCia402DriveCounters& counters() const noexcept { return counters_; }
  /// Most entries the heartbeat consumer can have (SimulatedCia402DriveParams::heartbeat_consumers).
  static constexpr std::size_t kHeartbeatConsumers = 4;
  /// State of 1016h entry `entry` (0-based: sub-index entry + 1); kOff for an entry out of range.
  HeartbeatConsumerState heartbeat_consumer(std::size_t entry) const noexcept;

  /// Device name 1008h.
  static constexpr std::string_view kDeviceNameText = "servoloop simulated CiA 402 servo drive";
  /// Software version 100Ah.
  static constexpr std::string_view kSoftwareVersionText = "servoloop-sim 0.1.0";

 private:
  enum class Access : std::uint8_t { kConst, kRo, kRw };
  struct Entry {
    std::uint16_t index = 0;
    std::uint8_t subindex = 0;
    std::uint8_t bits = 0;  // 8, 16, 32; 0 for strings
    Access access = Access::kRo;
    bool mappable = false;
    std::uint32_t value = 0;
    std::uint32_t initial = 0;
  };
  struct Transfer {  // the one SDO transfer in progress
    bool active = false;
    bool upload = false;
    std::uint16_t index = 0;
    std::uint8_t subindex = 0;
    bool toggle = false;
    std::size_t offset = 0;
    std::span<const char> source{};      // upload: the string being sent (the dictionary's, not a copy)
    std::array<std::uint8_t, 32> buffer{};  // download: the bytes received so far
    std::size_t size = 0;
  };
  struct Pdo {
    std::array<std::uint8_t, 8> data{};  // RPDO: last received, to apply at the next SYNC
    std::uint8_t len = 0;
    bool pending = false;
    std::uint32_t sync_count = 0;        // TPDO: SYNCs since the last transmission
    double event_elapsed_s = 0.0;        // TPDO: time since the last event-driven transmission
  };
  static constexpr std::size_t kPdos = 4;
  static constexpr std::size_t kOutbox = kMaxSimFramesPerCall;
  static constexpr std::size_t kLabelMax = 32;

  void build_dictionary();
  void add(std::uint16_t index, std::uint8_t sub, std::uint8_t bits, Access access, std::uint32_t value,
           bool mappable = false);
  Entry* find(std::uint16_t index, std::uint8_t subindex) noexcept;
  const Entry* find(std::uint16_t index, std::uint8_t subindex) const noexcept;
  bool index_exists(std::uint16_t index) const noexcept;
  std::uint32_t get(std::uint16_t index, std::uint8_t subindex = 0) const noexcept;
  void set(std::uint16_t index, std::uint8_t subindex, std::uint32_t value) noexcept;
  std::int32_t get_signed(std::uint16_t index) const noexcept;

  // dictionary writes (SDO and RPDO): check, store, act
  std::uint32_t check_write(const Entry& e, std::uint32_t value) const noexcept;
  std::uint32_t check_mapping(std::uint16_t map_index, std::uint8_t count) const noexcept;
  std::uint32_t write(Entry& e, std::uint32_t value) noexcept;
  void after_write(const Entry& e) noexcept;
  std::span<const char> string_value(std::uint16_t index) const noexcept;

  // communication
  void emit(const can::Frame& frame) noexcept;
  std::size_t flush(std::span<can::Frame> out) noexcept;
  void handle_nmt(const drivers::canopen::NmtMessage& m) noexcept;
  void boot_up() noexcept;
  void reset_dictionary(bool communication_only) noexcept;
  void handle_sdo(const can::Frame& frame) noexcept;
  void sdo_reply(const drivers::canopen::SdoMessage& m) noexcept;
  void sdo_abort(std::uint16_t index, std::uint8_t subindex, std::uint32_t code) noexcept;
  void sdo_initiate_upload(const drivers::canopen::SdoMessage& m) noexcept;
  void sdo_upload_segment(const drivers::canopen::SdoMessage& m) noexcept;
  void sdo_initiate_download(const drivers::canopen::SdoMessage& m) noexcept;
  void sdo_download_segment(const drivers::canopen::SdoMessage& m) noexcept;
  bool pdo_valid(std::uint16_t comm_index) const noexcept;
  drivers::canopen::PdoMapping mapping(std::uint16_t map_index) const noexcept;
  bool handle_rpdo(const can::Frame& frame) noexcept;
  void apply_rpdo(std::size_t i) noexcept;
  void handle_sync() noexcept;
  bool handle_heartbeat(const can::Frame& frame) noexcept;
  void reset_consumer(std::size_t entry) noexcept;
  void check_consumers() noexcept;
  void connection_lost() noexcept;
  void quick_stop_step(double dt_s) noexcept;
  double quick_stop_deceleration_rad_s2() const noexcept;
  void send_tpdo(std::size_t i) noexcept;

  // drive
  void on_controlword(std::uint16_t controlword) noexcept;
  void apply_command(drivers::cia402::Command c, bool reset_edge) noexcept;
  void enter(drivers::cia402::State s) noexcept;
  void raise_fault(std::uint16_t code, std::uint8_t register_bits) noexcept;
  void send_emcy(std::uint16_t code) noexcept;
  double control_torque(double dt_s) noexcept;
  double velocity_loop(double command_rad_s, double torque_ff_nm, double limit_nm, double dt_s) noexcept;
  void update_actuals() noexcept;
  void update_scaling() noexcept;
  bool write_string(std::uint16_t index, std::span<const std::uint8_t> data) noexcept;

  SimulatedCia402DriveParams params_;
  DcMotor plant_;
  std::vector<Entry> od_;  // sized at construction, never grows
  std::array<char, kLabelMax> label_{};
  std::size_t label_len_ = 0;
  Transfer transfer_{};
  std::array<Pdo, kPdos> rpdo_{};
  std::array<Pdo, kPdos> tpdo_{};
  std::array<can::Frame, kOutbox> outbox_{};
  std::size_t outbox_len_ = 0;
  drivers::canopen::NmtState nmt_ = drivers::canopen::NmtState::kBootUp;
  drivers::cia402::State state_ = drivers::cia402::State::kNotReadyToSwitchOn;
  std::uint16_t last_controlword_ = 0;
  bool booted_ = false;
  bool timed_out_ = false;
  std::int64_t now_ns_ = 0;             // time of the last handle()/step()
  std::int64_t next_heartbeat_ns_ = 0;
  drivers::cia402::Scaling scaling_{};  // from 608Fh, 6091h, 6076h
  double since_rpdo_s_ = 0.0;
  double following_error_s_ = 0.0;
  struct Consumer {
    HeartbeatConsumerState state = HeartbeatConsumerState::kOff;
    std::int64_t last_ns = 0;  // when its producer's last heartbeat came
  };
  std::array<Consumer, kHeartbeatConsumers> consumers_{};
  double quick_stop_velocity_rad_s_ = 0.0;  // the quick stop ramp's velocity (joint side)
  double velocity_integral_nm_ = 0.0;       // the velocity loop's integral term [N m]
  SimulatedCia402DriveCounters counters_{};
};

}  // namespace servoloop::sim
