#pragma once
// protocol=mit in servoloop-sim's --motor spec: its keys and the factory of the drive it names.
#include <cstddef>
#include <memory>
#include <string_view>

#include "servoloop/sim/motor_spec.hpp"
#include "servoloop/sim/robot_plant.hpp"
#include "servoloop/sim/simulated_drive.hpp"

namespace servoloop::sim {

/// Model simulated when a protocol=mit spec names none.
inline constexpr std::string_view kDefaultSimMitModel = "AK80-6";

/// The MIT-specific keys of a servoloop-sim --motor spec (besides the common ones).
inline constexpr std::string_view kSimMitKeys = "timeout_ms, reply_id, reply_len, temperature (model: a name from drivers::mit::known_models(), default AK80-6)";

/// Build a simulated MIT drive from a spec (protocol=mit). Throws ConfigError naming a bad key.
std::unique_ptr<SimulatedDrive> make_simulated_mit_drive(const MotorSpec& spec);

/// The same drive moving joint `joint` of `robot` (which must outlive it) instead of the spec's
/// own DcMotor (whose keys are then ignored).
std::unique_ptr<SimulatedDrive> make_simulated_mit_drive(const MotorSpec& spec, RobotPlant& robot, std::size_t joint);

}  // namespace servoloop::sim
