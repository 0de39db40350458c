#pragma once
// SimulatedDrive: the drive side of one protocol around a plant, as SimRunner serves it. Every
// protocol's simulated drive (MIT, ODrive CANSimple, CiA 402) implements it; one runner hosts any
// mix of them on one bus. handle() and step() are noexcept and allocation-free: the runner calls
// them for every received frame and every integration sub-step.
#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <string_view>

#include "servoloop/can/frame.hpp"

namespace servoloop::sim {

/// Most frames one handle() or step() call may write (the runner's reply buffer).
inline constexpr std::size_t kMaxSimFramesPerCall = 8;

/// Outcome of offering a received frame to a simulated drive.
struct SimHandleResult {
  bool mine = false;        ///< the frame was addressed to this drive (or broadcast to it)
  std::size_t replies = 0;  ///< frames written to the output span, to send now
};

class SimulatedDrive {
 public:
  virtual ~SimulatedDrive() = default;

  /// Protocol name as servoloop-sim's --motor protocol= key spells it ("mit", "odrive", "cia402").
  virtual std::string_view protocol() const noexcept = 0;

  /// Node id on the bus (the id the drive answers to; unique per protocol on a bus).
  virtual std::uint32_t node_id() const noexcept = 0;

  /// Offer a frame received at simulated time now_ns [ns]. Broadcast frames (NMT to all, SYNC)
  /// are offered to every drive; each returns mine = true if it acted on it.
  virtual SimHandleResult handle(const can::Frame& frame, std::int64_t now_ns,
                                 std::span<can::Frame> out) noexcept = 0;

  /// Advance one sub-step of dt_s [s] ending at simulated time now_ns [ns]: drive logic
  /// (timeouts, control law) and plant. Cyclic frames that fall due (heartbeats, periodic
  /// feedback) go to out; returns how many were written.
  virtual std::size_t step(double dt_s, std::int64_t now_ns, std::span<can::Frame> out) noexcept = 0;

  /// True while the drive applies its control law (motor mode, closed loop, Operation Enabled).
  virtual bool enabled() const noexcept = 0;
  /// True while a command timeout / watchdog has cut the torque.
  virtual bool timed_out() const noexcept { return false; }
  /// Joint position as the drive reports it [rad].
  virtual double position_rad() const noexcept = 0;
  /// Joint velocity [rad/s].
  virtual double velocity_rad_s() const noexcept = 0;
  /// Torque applied in the last sub-step [N m].
  virtual double torque_nm() const noexcept = 0;

  /// The drive's counters as one JSON object ({"rx_frames": 12, ...}); report time, allocates.
  virtual std::string counters_json() const = 0;
};

}  // namespace servoloop::sim
