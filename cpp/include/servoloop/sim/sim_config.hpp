#pragma once
// Setup-time helpers of servoloop-sim, kept in the library so they are unit tested: parsing a
// "--motor id=1,model=AK80-6,..." spec and writing the drives' state as one JSON line.
#include <span>
#include <string>
#include <string_view>

#include "servoloop/sim/dc_motor.hpp"
#include "servoloop/sim/sim_runner.hpp"
#include "servoloop/sim/simulated_mit_drive.hpp"

namespace servoloop::sim {

/// Model simulated when a motor spec names none.
inline constexpr std::string_view kDefaultSimModel = "AK80-6";

/// One simulated motor as given on the command line.
struct MotorSpec {
  std::string model{kDefaultSimModel};  ///< a name from drivers::mit::known_models()
  SimulatedMitDriveParams drive{};      ///< node id, limits (from the model), timeout, reply format
  DcMotorParams motor{};                ///< plant (defaults in docs/simulator.md)
  double position_rad = 0.0;            ///< initial joint position [rad]
};

/// Parse "id=N[,model=M][,inertia=..][,gear=..][,load_inertia=..][,viscous=..][,coulomb=..]
/// [,torque_limit=..][,timeout_ms=..][,position=..][,reply_id=..][,reply_len=6|8]
/// [,temperature=..]". Throws ConfigError naming the key, the value and what is accepted.
MotorSpec parse_motor_spec(std::string_view spec);

/// The keys parse_motor_spec accepts, comma-separated (for usage texts).
std::string_view motor_spec_keys() noexcept;

/// One line of JSON: {"event":event,"sim_time_s":..,"runner":{..},"motors":[{id, model, enabled,
/// timed_out, position, velocity, torque, counters{..}}, ..]}; specs[i] describes drive(i).
std::string state_json(const SimRunner& runner, std::span<const MotorSpec> specs, std::string_view event);

}  // namespace servoloop::sim
