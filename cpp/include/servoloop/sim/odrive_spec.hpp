#pragma once
// protocol=odrive in servoloop-sim's --motor spec: its keys and the factory of the axis it names.
#include <memory>
#include <string_view>

#include "servoloop/sim/motor_spec.hpp"
#include "servoloop/sim/simulated_drive.hpp"

namespace servoloop::sim {

/// The ODrive-specific keys of a servoloop-sim --motor spec (besides the common ones).
inline constexpr std::string_view kSimOdriveKeys =
    "heartbeat_ms, encoder_ms, torques_ms, watchdog_ms, pos_gain, vel_gain, vel_integrator_gain, vel_limit, "
    "vel_limit_tolerance, current_limit, kt, bus_voltage";

/// Build a simulated ODrive axis from a spec (protocol=odrive). Throws ConfigError naming a bad key.
std::unique_ptr<SimulatedDrive> make_simulated_odrive(const MotorSpec& spec);

}  // namespace servoloop::sim
