#pragma once
// The Drive interface: one motor driver (one joint) on a bus, whatever its protocol. The control
// loop routes received frames to drives, reads their joint state, and asks them to encode
// commands. Every method used in the cycle is noexcept and allocation-free.
#include <array>
#include <cstddef>
#include <cstdint>
#include <span>
#include <string_view>
#include <vector>

#include "servoloop/can/bus_load.hpp"
#include "servoloop/can/frame.hpp"
#include "servoloop/core/joint.hpp"

namespace servoloop::drivers {

/// Result of offering a received frame to a drive.
enum class FrameResult : std::uint8_t {
  kNotMine,    ///< frame belongs to another node or protocol
  kFeedback,   ///< valid feedback decoded into state()
  kMalformed,  ///< addressed to this drive but could not be decoded (counted, ignored)
  /// A frame on an id that only this drive's master sends (a command to this drive): another
  /// process or a second master is commanding it. Counted; the supervisor faults on it.
  kForeign,
};

/// What the drive's own messages say about its power stage.
enum class PowerState : std::uint8_t {
  kUnknown,   ///< the protocol does not report it (MIT mode), or nothing was heard yet
  kEnabled,   ///< applying commands (CiA 402 Operation Enabled, ODrive CLOSED_LOOP_CONTROL)
  kDisabled,  ///< powered down without a fault (idle, switched on but not enabled, rebooted)
  kFault,     ///< the drive reports a fault of its own (CiA 402 Fault, ODrive axis error)
};

/// How a joint is brought to rest when the supervisor latches a fault (`joints.<name>.fault.reaction`).
enum class FaultReaction : std::uint8_t {
  kDamp,        ///< velocity damping within the torque limit (drive-side kd where the drive has gains)
  kQuickStop,   ///< the drive's own quick stop (CiA 402 controlword, 605Ah/6085h)
  kHold,        ///< position hold by the drive's own gains at the position where the fault latched
  kZeroTorque,  ///< zero torque: the joint coasts
  kDisable,     ///< disable at once
};
/// Config spelling of each FaultReaction, indexed by its value.
inline constexpr std::array<std::string_view, 5> kFaultReactionNames{"damp", "quick_stop", "hold", "zero_torque",
                                                                    "disable"};

/// Drive-side control of one joint: the mode its drive runs in and the gains it is given, joint
/// side. A drive whose protocol carries gains in every frame (MIT) gets them from each command; an
/// ODrive is given them at enable (pos_gain = kp / kd, vel_gain = kd, vel_integrator_gain = ki,
/// converted to motor turns); 0 for kp and kd leaves the drive's own tuning (always for CiA 402).
struct DriveControl {
  CommandMode mode = CommandMode::kTorque;
  double kp_nm_per_rad = 0.0;    ///< stiffness [N m/rad]
  double kd_nm_s_per_rad = 0.0;  ///< damping, the velocity loop's gain [N m s/rad]
  double ki_nm_per_rad = 0.0;    ///< the velocity loop's integrator gain (ODrive) [N m/rad]
};

class Drive {
 public:
  virtual ~Drive() = default;

  /// Protocol name for diagnostics ("mit", ...).
  virtual std::string_view protocol() const noexcept = 0;

  /// Node id on the bus.
  virtual std::uint32_t node_id() const noexcept = 0;

  /// Decode a received frame if it is addressed to this drive.
  virtual FrameResult handle(const can::Frame& frame) noexcept = 0;

  /// Latest decoded joint state.
  virtual const JointState& state() const noexcept = 0;

  /// Number of valid feedback frames decoded so far (the watchdog watches it advance).
  virtual std::uint64_t feedback_count() const noexcept = 0;

  /// Frames that bring the drive from idle to accepting commands; returns the count written.
  virtual std::size_t encode_enable(std::span<can::Frame> out) noexcept = 0;

  /// Frames that disable the drive (no torque, motor unpowered); returns the count written.
  virtual std::size_t encode_disable(std::span<can::Frame> out) noexcept = 0;

  /// Frames carrying one cycle's command; returns the count written.
  virtual std::size_t encode_command(const JointCommand& cmd, std::span<can::Frame> out) noexcept = 0;

  /// True when the drive accepts commands (a CiA 402 drive: in Operation Enabled, which takes
  /// several encode_enable rounds; an ODrive: its heartbeat says CLOSED_LOOP_CONTROL). Until then
  /// the caller repeats encode_enable every round (Runtime::enable, the loop's recovery), so a
  /// drive whose enable must not be repeated (it restarts a state) makes its rounds idempotent.
  /// Drives that are ready once they answer keep the default.
  virtual bool ready() const noexcept { return true; }

  /// Smallest position step the drive reports [rad], joint side (its encoder or wire resolution);
  /// estimators take it as the measurement's quantization.
  virtual double position_resolution_rad() const noexcept = 0;

  /// The drive's power stage as its own messages report it (supervised while running).
  virtual PowerState power_state() const noexcept { return PowerState::kUnknown; }

  /// True when encode_command honours kp/kd/position (the drive closes an impedance loop itself,
  /// MIT mode): damping and holding need no host feedback.
  virtual bool drive_side_gains() const noexcept { return false; }

  /// What encode_command's target is (a drive with drive_side_gains() honours every field and
  /// keeps kTorque): the loop's resting and fault-reaction commands depend on it.
  virtual CommandMode command_mode() const noexcept { return CommandMode::kTorque; }

  /// Frames that start the drive's own quick stop (decelerate, then disable); 0 = it has none.
  virtual std::size_t encode_quick_stop(std::span<can::Frame> out) noexcept {
    (void)out;
    return 0;
  }

  /// Largest number of frames any encode_* call writes (sizes the loop's send batch).
  virtual std::size_t max_frames_per_call() const noexcept { return 1; }

  /// Every frame the running drive and its host exchange, each with how often (the bus-load
  /// planner's input, can/bus_load.hpp; set-up time).
  virtual std::vector<can::PlannedFrame> planned_frames() const = 0;
};

/// The command that asks nothing of a drive: zero torque; a drive following a position target is
/// sent where it is measured (it stands, braking with its own loop, instead of seeking 0); a
/// velocity-mode drive zero velocity.
inline JointCommand resting_command(const Drive& d) noexcept {
  JointCommand c{};
  if (d.command_mode() == CommandMode::kPosition) c.position_rad = d.state().position_rad;
  return c;
}

}  // namespace servoloop::drivers
