#pragma once
// protocol=cia402 in servoloop-sim's --motor spec: its keys and the factory of the drive it names.
#include <memory>
#include <string_view>

#include "servoloop/sim/motor_spec.hpp"
#include "servoloop/sim/simulated_drive.hpp"

namespace servoloop::sim {

/// The CiA 402-specific keys of a servoloop-sim --motor spec (besides the common ones).
inline constexpr std::string_view kSimCia402Keys =
    "increments, rated_torque_mnm, max_torque, heartbeat_ms, following_error, timeout_ms, pos_gain, kv, tn_ms, "
    "kp, kd (former CSP keys: kd = kv, kp = kv * pos_gain) "
    "(id 1..127; gear from the common key)";

/// Build a simulated CiA 402 drive from a spec (protocol=cia402). Throws ConfigError naming a bad key.
std::unique_ptr<SimulatedDrive> make_simulated_cia402(const MotorSpec& spec);

}  // namespace servoloop::sim
