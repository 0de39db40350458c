#pragma once
// The control loop of DESIGN.md: time-triggered cycles on an absolute timeline. cycle() runs
// steps 2-7 (read, supervise, control, write, publish) and is noexcept and allocation-free;
// run() adds step 1 (clock_nanosleep TIMER_ABSTIME) on the real clock. Lockstep simulation
// calls cycle() directly with simulated time.
#include <atomic>
#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <vector>

#include "servoloop/can/bus.hpp"
#include "servoloop/can/bus_load.hpp"
#include "servoloop/control/controller.hpp"
#include "servoloop/control/jerk_limited_filter.hpp"
#include "servoloop/core/seqlock.hpp"
#include "servoloop/core/spsc_ring.hpp"
#include "servoloop/drivers/canopen_codec.hpp"
#include "servoloop/drivers/drive.hpp"
#include "servoloop/rt/joint_estimator.hpp"
#include "servoloop/rt/stats.hpp"
#include "servoloop/rt/supervisor.hpp"
#include "servoloop/rt/telemetry.hpp"

namespace servoloop::rt {

/// What the loop does with a joint while a fault is latched, and when it disables its drive.
struct JointReaction {
  drivers::FaultReaction kind = drivers::FaultReaction::kDamp;
  /// kDamp: tau = -d v within the torque limit [N m s/rad]; the drive's own kd where it has gains
  /// (no host feedback needed). Without fresh feedback and gains, the drive's quick stop if it has
  /// one, else zero torque.
  double damping_nm_s_per_rad = 0.0;
  double hold_kp_nm_per_rad = 0.0;    ///< kHold: drive-side stiffness at the fault position [N m/rad]
  double hold_kd_nm_s_per_rad = 0.0;  ///< kHold: drive-side damping [N m s/rad]
  std::uint32_t disable_cycles = 500;  ///< cycles after the fault at which the drive is disabled at the latest
  double rest_velocity_rad_s = 0.05;   ///< |v| below this on rest_cycles fresh samples in a row = at rest: disable
  std::uint32_t rest_cycles = 10;
};

/// A joint as the loop sees it: its drive, the bus it is on, its torque limit.
struct LoopJoint {
  drivers::Drive* drive = nullptr;
  std::size_t bus = 0;              ///< index into the loop's buses
  double torque_limit_nm = 0.0;     ///< |command| is clamped to this [N m]
  JointLimits limits;
  /// When set, the client's position setpoint is a target the joint's setpoint reaches through
  /// a control::JerkLimitedFilter within these limits [rad/s, rad/s^2, rad/s^3].
  std::optional<control::MotionLimits> setpoint_limits;
  /// When set (not owned; outlives the loop), the joint's controller sees this estimator's
  /// position and velocity instead of the drive's; it is fed each new measured position.
  JointEstimator* estimator = nullptr;
  JointReaction reaction;  ///< what it does while a fault is latched
  /// What its controller has the drive follow. kVelocity without setpoint_limits: the setpoint's
  /// position is the integral of its velocity from where the joint was when control (re)started,
  /// so the following error means something.
  CommandMode mode = CommandMode::kTorque;
};

/// A controller and the joints (indices into the loop's joints) it drives, in its order.
struct ControllerGroup {
  control::Controller* controller = nullptr;
  std::vector<std::size_t> joints;
};

/// What the loop does on one bus besides the drives' frames.
struct LoopBusOptions {
  /// Send a SYNC (drivers::canopen::encode_sync on sync_id) after all command frames of this bus
  /// each cycle: CiA 402 drives latch their RPDOs on it.
  bool send_sync = false;
  std::uint32_t sync_id = drivers::canopen::kSyncId;  ///< standard CAN id of the SYNC (<= 0x7FF)
  /// Send the daemon's CANopen heartbeat (COB-ID 0x700 + heartbeat_node_id, NMT operational)
  /// every this many cycles, from the first cycle to the last: drives that consume it (1016h)
  /// stop on their own when it stops. 0 = none.
  std::uint32_t heartbeat_cycles = 0;
  std::uint8_t heartbeat_node_id = 127;  ///< 1..127
  /// The bus's bit rates, for the load its frames are measured to take (LoopBusStatus).
  can::BitRates rates{1e6, 1e6};
};

struct LoopParams {
  double rate_hz = 1000.0;           ///< cycle rate [Hz]
  std::size_t telemetry_decimation = 1;  ///< publish every Nth cycle
  SupervisorParams supervisor;
  /// Per bus, by index; buses without an entry get the defaults (no SYNC).
  std::vector<LoopBusOptions> buses;
  /// Cycles of the stop sequence: after a stop request every drive gets its disable frames
  /// (then the bus's SYNC) in this many consecutive cycles, so one refused or lost frame does
  /// not leave a drive enabled. >= 1.
  std::uint32_t stop_cycles = 3;
  /// A reset (request_reset) re-enables the drives that need it for at most this many cycles;
  /// then the fault stays and the drives are disabled again. >= 1.
  std::uint32_t recovery_cycles = 1000;
  /// During a recovery, drives not ready get their enable frames every this many cycles (CiA 402
  /// steps one state per round; ODrive confirms by heartbeat). >= 1.
  std::uint32_t enable_round_cycles = 10;
};

/// One joint's drive as the loop saw it, published every cycle.
struct LoopJointStatus {
  drivers::PowerState power = drivers::PowerState::kUnknown;  ///< what the drive reports
  bool ready = false;             ///< Drive::ready()
  bool disabled = false;          ///< the fault reaction disabled it (a reset re-enables it)
  std::uint64_t foreign_frames = 0;  ///< frames on its command ids from another sender
};

/// One bus as the loop saw it, published every cycle.
struct LoopBusStatus {
  can::BusHealth health;               ///< as read in this cycle's read phase
  std::uint32_t refused_cycles = 0;    ///< consecutive cycles in which the bus refused frames
  std::uint64_t tx_dropped = 0;        ///< frames not sent because the bus refused them (not retried)
  std::uint64_t sync_frames = 0;       ///< SYNC frames sent
  std::uint64_t reinits = 0;           ///< times the drives on this bus were sent their enable frames again
  bool reinit_pending = false;         ///< a controller restart / reopen was seen; enable frames are due
  /// Bits of the frames this loop sent and received on the bus (can::frame_bits of each: its own
  /// stuff bits), and their share of the bus's time and bits per second over the last whole
  /// second of cycles. Frames of other nodes that our filters keep out are not seen.
  std::uint64_t wire_bits = 0;
  double load_percent = 0.0;
  double bits_per_s = 0.0;
};

/// Setpoints for every joint, written by clients through a Seqlock.
struct SetpointTable {
  std::array<Setpoint, kMaxJoints> joints{};
};

/// Everything a client may ask about the running loop (published every cycle).
struct LoopStatus {
  TelemetryRecord last;               ///< the latest cycle's record
  Fault fault;
  std::uint64_t overruns = 0;         ///< cycles that started after their deadline + period
  std::uint64_t missed_replies = 0;   ///< joint-cycles without new feedback
  std::uint64_t rx_frames = 0, rx_unrouted = 0, rx_malformed = 0, tx_frames = 0, tx_failed = 0;
  std::uint64_t telemetry_dropped = 0;
  std::uint64_t recoveries = 0;         ///< resets that ended with every drive enabled (state running)
  std::uint64_t recovery_failures = 0;  ///< resets that ran out of recovery_cycles
  std::uint64_t stop_frames_refused = 0;  ///< frames of the stop sequence a bus refused (then resent by Runtime::stop)
  std::array<LoopJointStatus, kMaxJoints> joints{};
  std::array<LoopBusStatus, kMaxBuses> buses{};
  std::uint8_t bus_count = 0;
  DurationSummary wake_latency;       ///< wake-up minus deadline
  DurationSummary compute;            ///< read..publish
};

/// Faults (docs/safety.md): from the cycle a fault latches, every joint runs its JointReaction
/// and its drive is disabled once at rest or after disable_cycles; a reset (request_reset) then
/// re-enables the drives that need it (kRecovering) and resumes holding where each joint is.
/// Bus faults (docs/architecture.md "Bus faults"): each cycle reads every bus's health();
/// bus-off, down and tx_blocked_cycles of refused sends latch a fault. Refused frames are
/// dropped, never queued: the next cycle sends fresh ones. A controller restart or a reopen marks
/// the bus's drives for re-initialisation: the next recovery (or running cycle) enables them.
class ControlLoop {
 public:
  /// Throws Error/ConfigError for inconsistent joints, groups or bus options.
  ControlLoop(LoopParams params, std::vector<can::Bus*> buses, std::vector<LoopJoint> joints,
              std::vector<ControllerGroup> groups, std::size_t telemetry_capacity);

  /// One cycle (steps 2-7) for the deadline deadline_ns, woken at wake_ns. noexcept, no allocation.
  void cycle(std::int64_t deadline_ns, std::int64_t wake_ns) noexcept;

  /// Run cycles on CLOCK_MONOTONIC from the next period boundary until the stop sequence has
  /// ended: a request_stop() or `stop` becoming true (read every cycle) starts it.
  void run(const std::atomic<bool>& stop) noexcept;

  /// Ask the loop to stop (any thread, async-signal-safe): from its next cycle on, joints that
  /// were running are brought to rest by their fault reaction (JointReaction) and disabled once
  /// at rest or after disable_cycles, the others get their disable frames at once; after
  /// LoopParams::stop_cycles cycles of disable frames for every drive it reaches
  /// LoopState::kStopped and run() returns. The first brake-or-disable frame therefore leaves
  /// within one period (plus the wake-up latency) of the request, whatever other threads do.
  void request_stop() noexcept { stop_requested_.store(true, std::memory_order_release); }

  /// True once the stop sequence has sent its last cycle of disable frames (the loop's own
  /// thread, or lockstep; other threads read status()).
  bool stopped() const noexcept { return state_ == LoopState::kStopped; }

  /// Drain received frames and route them to the drives (step 2; also used before run()).
  void read_feedback() noexcept;

  /// Index of the bus joint i is on.
  std::size_t joint_bus(std::size_t i) const noexcept { return joints_[i].bus; }

  /// Start supervising: current feedback counts become the baseline; state -> running.
  void arm() noexcept;

  /// Ask the loop to clear a latched fault (any thread): from its next cycle it re-enables the
  /// drives that need it and returns to running once every drive is ready with fresh feedback
  /// and the supervisor clears (LoopStatus::recoveries), or gives up after recovery_cycles
  /// (LoopStatus::recovery_failures, the drives disabled again).
  void request_reset() noexcept { reset_requested_.store(true, std::memory_order_release); }

  Seqlock<SetpointTable>& setpoints() noexcept { return setpoints_; }
  const Seqlock<LoopStatus>& status() const noexcept { return status_; }
  SpscRing<TelemetryRecord>& telemetry() noexcept { return telemetry_; }
  std::int64_t period_ns() const noexcept { return period_ns_; }
  std::size_t joint_count() const noexcept { return joints_.size(); }

 private:
  void observe_buses() noexcept;
  void supervise(bool overran) noexcept;
  void reset_controllers() noexcept;
  void shape_setpoints() noexcept;
  void estimate() noexcept;
  JointState controller_state(std::size_t joint) const noexcept;
  void compute_commands() noexcept;
  void write_commands() noexcept;
  void write_bus(std::size_t b) noexcept;
  void count_wire(std::size_t b, const can::Frame& frame) noexcept;
  void roll_wire_windows() noexcept;
  std::size_t encode_output(std::size_t joint, std::span<can::Frame> out) noexcept;
  void enter_stop() noexcept;
  void enter_fault() noexcept;
  void start_reactions() noexcept;
  void stop_step() noexcept;
  void react() noexcept;
  void reaction_output(std::size_t joint) noexcept;
  void begin_recovery() noexcept;
  void recover() noexcept;
  bool drive_up(std::size_t joint) const noexcept;
  void hold_where_joints_are() noexcept;
  JointCommand resting_command(std::size_t joint) const noexcept;
  void integrate_velocity_setpoints() noexcept;

  /// What a joint's frames are this cycle.
  enum class Output : std::uint8_t { kCommand, kEnable, kDisable, kQuickStop };
  void publish(std::int64_t deadline_ns, std::int64_t wake_ns, std::int64_t compute_ns) noexcept;

  LoopParams params_;
  std::int64_t period_ns_;
  std::vector<can::Bus*> buses_;
  std::vector<LoopJoint> joints_;
  std::vector<ControllerGroup> groups_;
  Supervisor supervisor_;
  SpscRing<TelemetryRecord> telemetry_;
  Seqlock<SetpointTable> setpoints_;
  Seqlock<LoopStatus> status_;
  std::atomic<bool> reset_requested_{false};
  std::atomic<bool> stop_requested_{false};
  static_assert(std::atomic<bool>::is_always_lock_free, "request_stop() must be async-signal-safe");

  // Preallocated workspace (sized at construction).
  std::vector<can::Frame> rx_;
  std::vector<std::vector<can::Frame>> tx_;  // per bus
  std::vector<JointObservation> observations_;
  std::vector<JointState> group_states_;
  std::vector<Setpoint> group_setpoints_;
  std::vector<JointCommand> group_commands_;
  std::vector<JointCommand> commands_;
  SetpointTable current_setpoints_;
  std::vector<std::optional<control::JerkLimitedFilter>> shapers_;  // per joint, if limited
  std::vector<std::uint64_t> estimated_count_;  // per joint: feedback count last estimated from
  std::vector<LoopBusStatus> bus_status_;        // per bus
  struct WireWindow {
    std::int64_t busy_ns = 0;
    std::uint64_t bits = 0;
  };
  std::vector<WireWindow> wire_windows_;         // per bus: the second being measured
  std::uint64_t wire_window_cycles_ = 1;         // cycles in that second
  std::uint64_t wire_rolled_cycle_ = 0;          // the cycle that last published a second
  std::vector<BusObservation> bus_observations_;  // per bus
  std::vector<Output> outputs_;                   // per joint, this cycle
  std::vector<std::uint64_t> foreign_;            // per joint: foreign frames routed to it
  // Fault reaction, per joint: cycles since the fault, fresh at-rest samples in a row, disabled
  // by the reaction, position held (kHold); recovery: enable still due, feedback count at start.
  std::vector<std::uint32_t> reaction_cycles_, rest_count_;
  std::vector<bool> disabled_, needs_enable_, reacting_;  // reacting_: enabled at the reset, still braking
  std::vector<double> hold_position_;
  std::vector<double> integrated_position_;  // per joint: kVelocity joints' integrated setpoint [rad]
  std::vector<std::uint64_t> recovery_count_;
  std::uint32_t recovery_cycle_ = 0;
  std::uint64_t recoveries_ = 0, recovery_failures_ = 0, stop_frames_refused_ = 0;
  // After a recovery the joints hold where they are until a client stores a new setpoint.
  bool holding_ = false;
  std::uint64_t hold_version_ = 0;
  SetpointTable hold_table_;

  LoopState state_ = LoopState::kStarting;
  std::uint64_t cycle_ = 0;
  std::uint32_t stop_cycles_left_ = 0;  // disable cycles still to send while kStopping
  std::uint64_t overruns_ = 0;
  std::uint64_t rx_frames_ = 0, rx_unrouted_ = 0, rx_malformed_ = 0, tx_frames_ = 0, tx_failed_ = 0;
  DurationStats wake_stats_;
  DurationStats compute_stats_;
  LoopStatus status_scratch_;
};

}  // namespace servoloop::rt
