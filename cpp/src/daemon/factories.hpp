#pragma once
// Config -> objects: buses, drives (through the drivers' protocol table) and controllers
// (through the controller table); which class implements which choice is said in those tables.
#include <memory>
#include <optional>

#include "servoloop/can/bus.hpp"
#include "servoloop/control/controller.hpp"
#include "servoloop/control/trajectory.hpp"
#include "servoloop/daemon/config.hpp"
#include "servoloop/drivers/drive.hpp"

namespace servoloop::daemon {

/// Open the bus a BusConfig names (SocketCAN).
std::unique_ptr<can::Bus> make_bus(const BusConfig& bus);

/// The drive for a joint's protocol, node id, model and drive settings.
std::unique_ptr<drivers::Drive> make_drive(const JointConfig& joint);

/// The joint's own controller, running at rate_hz.
std::unique_ptr<control::Controller> make_controller(const JointConfig& joint, double rate_hz);

/// The controller of a group of joints (config.joints[group.indices[k]] is its k-th joint).
std::unique_ptr<control::Controller> make_group_controller(const GroupConfig& group, const Config& config);

/// Limits of the joint's setpoint shaper (rt::LoopJoint::setpoint_limits), none without a
/// [joints.<name>.trajectory] table.
std::optional<control::MotionLimits> setpoint_limits(const JointConfig& joint);

}  // namespace servoloop::daemon
