#pragma once
// What every trajectory generator shares: limits, a motion state, a sample at time t and the
// interface the control loop reads setpoints from. Positions are in the joint's unit [u] (rad
// or m); velocity [u/s], acceleration [u/s^2], jerk [u/s^3]; times in seconds.
// docs/limits_and_trajectories.md gives the equations of each generator.
#include <limits>
#include <string_view>

#include "servoloop/core/describe.hpp"

namespace servoloop::control {

/// Symmetric motion limits; each must be finite and > 0 (max_jerk may be +inf where a type
/// says so).
struct MotionLimits {
  double max_velocity = 0.0;      ///< |v| limit [u/s]
  double max_acceleration = 0.0;  ///< |a| limit [u/s^2]
  double max_jerk = std::numeric_limits<double>::infinity();  ///< |j| limit [u/s^3]

  /// Throws ConfigError naming `who`, the bad field and what would be accepted.
  void validate(std::string_view who, bool jerk_may_be_infinite = false) const;
};

/// The daemon's `joints.<name>.trajectory` keys (joint units: rad).
template <class V, class P>
  requires described_as<P, MotionLimits>
constexpr void describe(V&& v, P& p) {
  v(Param{"max_velocity", number_above(0, "[rad/s]"), "bound on the setpoint's |velocity|", kRequired},
    p.max_velocity);
  v(Param{"max_acceleration", number_above(0, "[rad/s^2]"), "bound on the setpoint's |acceleration|", kRequired},
    p.max_acceleration);
  v(Param{"max_jerk", number_above(0, "[rad/s^3]"), "bound on the setpoint's |jerk|", kRequired}, p.max_jerk);
}

/// Position, velocity and acceleration of one axis at one instant.
struct MotionState {
  double position = 0.0;      ///< [u]
  double velocity = 0.0;      ///< [u/s]
  double acceleration = 0.0;  ///< [u/s^2]
};

/// A trajectory evaluated at one time.
struct TrajectorySample {
  double position = 0.0;      ///< [u]
  double velocity = 0.0;      ///< [u/s]
  double acceleration = 0.0;  ///< [u/s^2]
  double jerk = 0.0;          ///< [u/s^3]
};

/// A one-axis setpoint generator defined on [0, duration()]: sample() is noexcept, allocates
/// nothing, and clamps t to that interval (before 0 the start, after the end the end sample).
class Trajectory {
 public:
  virtual ~Trajectory() = default;
  /// Length of the motion [s].
  virtual double duration() const noexcept = 0;
  /// Position, velocity, acceleration and jerk at t [s] from the start.
  virtual TrajectorySample sample(double t_s) const noexcept = 0;
};

}  // namespace servoloop::control
