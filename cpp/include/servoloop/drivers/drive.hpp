#pragma once
// The Drive interface: one motor driver (one joint) on a bus, whatever its protocol. The control
// loop routes received frames to drives, reads their joint state, and asks them to encode
// commands. Every method used in the cycle is noexcept and allocation-free.
#include <cstddef>
#include <cstdint>
#include <span>
#include <string_view>

#include "servoloop/can/frame.hpp"
#include "servoloop/core/joint.hpp"

namespace servoloop::drivers {

/// Result of offering a received frame to a drive.
enum class FrameResult : std::uint8_t {
  kNotMine,    ///< frame belongs to another node or protocol
  kFeedback,   ///< valid feedback decoded into state()
  kMalformed,  ///< addressed to this drive but could not be decoded (counted, ignored)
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
  /// several encode_enable rounds). Drives that are ready once they answer keep the default.
  virtual bool ready() const noexcept { return true; }

  /// Smallest position step the drive reports [rad], joint side (its encoder or wire resolution);
  /// estimators take it as the measurement's quantization.
  virtual double position_resolution_rad() const noexcept = 0;

  /// Largest number of frames any encode_* call writes (sizes the loop's send batch).
  virtual std::size_t max_frames_per_call() const noexcept { return 1; }
};

}  // namespace servoloop::drivers
