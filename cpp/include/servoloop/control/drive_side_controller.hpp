#pragma once
// DriveSideController: the host's half of drive-side control (controller types drive_position and
// drive_velocity). The drive closes the fast loop at its own rate (position/velocity cascade, or
// the MIT actuator's impedance law); each cycle the host sends the setpoint as the drive's target
// with velocity feedforward from the same setpoint, the drive-side gains where the protocol
// carries them in the frame, and a torque feedforward from a model of the arm: none, gravity
// g(q_d), or the full inverse dynamics M(q_d) qdd_d + C(q_d, qd_d) qd_d + g(q_d) (section 4.1 of
// the control discussion: the feedback only corrects what the model misses).
#include <array>
#include <cstdint>
#include <memory>
#include <span>
#include <string_view>
#include <vector>

#include <Eigen/Core>

#include "servoloop/control/controller.hpp"
#include "servoloop/control/feedforward.hpp"

namespace servoloop::control {

/// The torque feedforward a DriveSideController sends (`controller.feedforward`).
enum class Feedforward : std::uint8_t {
  kNone,             ///< the setpoint's own torque_ff only
  kGravity,          ///< + g(q_d): ID(q_d, 0, 0)
  kInverseDynamics,  ///< + ID(q_d, qd_d, qdd_d) = M qdd_d + C qd_d + g
};
/// Config spelling of each Feedforward, indexed by its value.
inline constexpr std::array<std::string_view, 3> kFeedforwardNames{"none", "gravity", "inverse_dynamics"};

/// One joint of a DriveSideController.
struct DriveSideJoint {
  double kp_nm_per_rad = 0.0;    ///< drive-side stiffness sent in each command (0 in velocity mode)
  double kd_nm_s_per_rad = 0.0;  ///< drive-side damping sent in each command
  double torque_limit_nm = 0.0;  ///< |torque feedforward| bound [N m] (> 0)
};

class DriveSideController final : public Controller {
 public:
  /// `mode`: kPosition or kVelocity (ConfigError for kTorque). `model`: needed unless feedforward
  /// is kNone (ConfigError), with dof() == joints.size(). Gains finite and >= 0, limits > 0.
  DriveSideController(CommandMode mode, std::vector<DriveSideJoint> joints, Feedforward feedforward,
                      std::unique_ptr<InverseDynamicsModel> model);

  std::size_t size() const noexcept override { return joints_.size(); }
  /// Per joint: position = setpoint position (position mode), velocity = setpoint velocity, the
  /// gains, torque = feedforward + setpoint torque_ff within the limit. A non-finite feedforward
  /// (a setpoint the model cannot take) sends the setpoint's torque_ff alone.
  void update(std::span<const JointState> states, std::span<const Setpoint> setpoints,
              std::span<JointCommand> commands) noexcept override;
  void reset() noexcept override {}

  CommandMode mode() const noexcept { return mode_; }
  Feedforward feedforward() const noexcept { return feedforward_; }

 private:
  CommandMode mode_;
  std::vector<DriveSideJoint> joints_;
  Feedforward feedforward_;
  std::unique_ptr<InverseDynamicsModel> model_;
  Eigen::VectorXd q_, qd_, qdd_, tau_;  // the model's inputs and output, sized at construction
};

}  // namespace servoloop::control
