#pragma once
// SimulatedMitDrive: the drive side of the MIT protocol around a DcMotor plant. It answers every
// frame on its node id the way Ben Katz's firmware does (reply first, with the state at receipt,
// then act on the frame), runs the impedance law tau = kp (p_des - p) + kd (v_des - v) + t_ff at
// every sub-step while in motor mode, and cuts torque when commands stop for longer than its
// timeout. handle() and step() are noexcept and allocation-free.
#include <cstdint>
#include <span>
#include <string>
#include <string_view>

#include "servoloop/can/frame.hpp"
#include "servoloop/drivers/mit_codec.hpp"
#include "servoloop/sim/dc_motor.hpp"
#include "servoloop/sim/robot_plant.hpp"
#include "servoloop/sim/simulated_drive.hpp"

namespace servoloop::sim {

/// Default command timeout of a simulated drive [ns] (docs/simulator.md "Timeout").
inline constexpr std::int64_t kDefaultMitTimeoutNs = 100'000'000;

/// Drive-side configuration.
struct SimulatedMitDriveParams {
  std::uint32_t node_id = 1;                               ///< commands arrive on this CAN id (1..255)
  drivers::mit::MitLimits limits{};                        ///< ranges of the model being simulated
  std::uint32_t reply_can_id = drivers::mit::kDefaultReplyId;  ///< CAN id replies are sent on
  drivers::mit::MitReplyFormat reply_format = drivers::mit::MitReplyFormat::kLong8;  ///< 6 or 8 bytes
  std::int64_t timeout_ns = kDefaultMitTimeoutNs;          ///< torque cut after this long without a command; 0 = never
  int temperature_c = 25;                                  ///< reported in 8-byte replies [deg C]
};

/// Throws ConfigError naming the bad field.
void validate(const SimulatedMitDriveParams& params);

/// What the drive has seen and done.
struct SimulatedMitDriveCounters {
  std::uint64_t rx_frames = 0;   ///< frames on our node id
  std::uint64_t tx_frames = 0;   ///< replies produced
  std::uint64_t malformed = 0;   ///< frames on our node id that were not 8-byte data frames
  std::uint64_t commands = 0;    ///< impedance commands accepted
  std::uint64_t enters = 0;      ///< enter-motor-mode frames
  std::uint64_t exits = 0;       ///< exit-motor-mode frames
  std::uint64_t zeros = 0;       ///< set-zero frames
  std::uint64_t timeouts = 0;    ///< times the command timeout cut the torque
};

class SimulatedMitDrive final : public SimulatedDrive {
 public:
  /// The plant starts at rest at position_rad (joint side, before any set-zero).
  SimulatedMitDrive(const SimulatedMitDriveParams& params, const DcMotorParams& motor, double position_rad = 0.0);

  /// The drive moves joint `joint` of `robot` (which must outlive it): it sets that joint's torque
  /// each sub-step and the runner integrates the robot after every drive has (SimRunner::add_plant).
  /// Throws ConfigError if the joint does not exist.
  SimulatedMitDrive(const SimulatedMitDriveParams& params, RobotPlant& robot, std::size_t joint);

  /// Offer a received frame. When it is on our node id, act on it and return true with the
  /// reply in `reply` (also for malformed frames: false, nothing sent, counted).
  bool handle(const can::Frame& frame, can::Frame& reply) noexcept;

  /// Advance one sub-step of dt_s [s]: timeout bookkeeping, impedance law, plant.
  void step(double dt_s) noexcept;

  // SimulatedDrive: the two calls above, as the runner makes them (MIT drives send no cyclic frames).
  std::string_view protocol() const noexcept override { return drivers::mit::kProtocolName; }
  std::uint32_t node_id() const noexcept override { return params_.node_id; }
  SimHandleResult handle(const can::Frame& frame, std::int64_t now_ns, std::span<can::Frame> out) noexcept override;
  std::size_t step(double dt_s, std::int64_t now_ns, std::span<can::Frame> out) noexcept override;
  std::string counters_json() const override;

  /// The reply the drive would send now.
  can::Frame make_reply() const noexcept;

  bool enabled() const noexcept override { return enabled_; }
  /// Position as the drive reports it (plant position minus the set-zero offset) [rad].
  double position_rad() const noexcept override { return plant_position_rad() - zero_offset_rad_; }
  double velocity_rad_s() const noexcept override;
  /// Torque applied in the last sub-step [N m].
  double torque_nm() const noexcept override;
  /// True while the last command has timed out (torque cut until the next command).
  bool timed_out() const noexcept override { return timed_out_; }
  const drivers::mit::Command& command() const noexcept { return command_; }
  const SimulatedMitDriveParams& params() const noexcept { return params_; }
  /// The drive's own plant (unused while it moves a robot joint).
  const DcMotor& plant() const noexcept { return plant_; }
  DcMotor& plant() noexcept { return plant_; }
  /// The robot it moves, or nullptr when it moves its own DcMotor.
  const RobotPlant* robot() const noexcept { return robot_; }
  const SimulatedMitDriveCounters& counters() const noexcept { return counters_; }

 private:
  void act_on(const can::Frame& frame) noexcept;
  double impedance_torque() const noexcept;
  double plant_position_rad() const noexcept;

  SimulatedMitDriveParams params_;
  DcMotor plant_;
  RobotPlant* robot_ = nullptr;  // when set, joint_ of it is the plant instead of plant_
  std::size_t joint_ = 0;
  drivers::mit::Command command_{};  // zero command: kp = kd = t_ff = 0
  bool enabled_ = false;
  bool timed_out_ = false;
  double since_command_s_ = 0.0;
  double zero_offset_rad_ = 0.0;
  SimulatedMitDriveCounters counters_{};
};

}  // namespace servoloop::sim
