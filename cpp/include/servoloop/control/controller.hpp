#pragma once
// The controller interface the control loop runs: a controller owns a group of joints and turns
// their measured states and setpoints into drive commands, once per cycle, without allocating.
#include <cstddef>
#include <span>

#include "servoloop/core/joint.hpp"

namespace servoloop::control {

class Controller {
 public:
  virtual ~Controller() = default;

  /// Number of joints this controller drives (sizes of every span below).
  virtual std::size_t size() const noexcept = 0;

  /// One control step: states and setpoints in, commands out. noexcept, allocation-free.
  virtual void update(std::span<const JointState> states,
                      std::span<const Setpoint> setpoints,
                      std::span<JointCommand> commands) noexcept = 0;

  /// Forget dynamic state (integrators, filters, previous samples) before (re)starting control.
  virtual void reset() noexcept = 0;
};

}  // namespace servoloop::control
