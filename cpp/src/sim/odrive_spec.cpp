#include "servoloop/sim/odrive_spec.hpp"

#include <cmath>
#include <cstdint>
#include <limits>
#include <string>

#include "servoloop/sim/simulated_odrive_axis.hpp"
#include "spec_options.hpp"

namespace servoloop::sim {

namespace od = drivers::odrive;

namespace {

std::int64_t ms_to_ns(double ms) { return static_cast<std::int64_t>(std::llround(ms * 1e6)); }

}  // namespace

std::unique_ptr<SimulatedDrive> make_simulated_odrive(const MotorSpec& spec) {
  SpecOptions opts(spec);
  if (!spec.model.empty()) opts.bad("model", spec.model, "no model key for protocol=odrive");
  if (spec.node_id >= od::kBroadcastNodeId) opts.bad("id", std::to_string(spec.node_id), "integer 0..62");
  SimulatedOdriveParams p;
  p.node_id = spec.node_id;
  const char* period = "number 0..60000 [ms], 0 turns the message off";
  p.heartbeat_period_ns = ms_to_ns(opts.number("heartbeat_ms", 100.0, 0.0, 60000.0, period));
  p.encoder_period_ns = ms_to_ns(opts.number("encoder_ms", 10.0, 0.0, 60000.0, period));
  p.torques_period_ns = ms_to_ns(opts.number("torques_ms", 0.0, 0.0, 60000.0, period));
  // As if configured in the firmware before start; 0 = the firmware's default (watchdog off),
  // which the host's set-up then enables over CAN.
  p.watchdog_timeout_ns =
      ms_to_ns(opts.number("watchdog_ms", 0.0, 0.0, 1e6, "number 0..1e6 [ms], 0 = off (the firmware default)"));
  auto f = [&opts](const char* key, float fallback, double lo, double hi, const char* accepted) {
    return static_cast<float>(opts.number(key, fallback, lo, hi, accepted));
  };
  p.pos_gain = f("pos_gain", p.pos_gain, 0.0, 1e6, "number 0..1e6 [(turn/s)/turn]");
  p.vel_gain = f("vel_gain", p.vel_gain, 0.0, 1e6, "number 0..1e6 [N m/(turn/s)]");
  p.vel_integrator_gain = f("vel_integrator_gain", p.vel_integrator_gain, 0.0, 1e6, "number 0..1e6 [N m/turn]");
  p.vel_limit_turns_s = f("vel_limit", p.vel_limit_turns_s, 1e-6, 1e6, "number > 0 [turn/s]");
  p.vel_limit_tolerance = f("vel_limit_tolerance", p.vel_limit_tolerance, 1.0, 1e6,
                            "number 1..1e6 [ratio to vel_limit at which the axis disarms]");
  p.current_limit_a = f("current_limit", p.current_limit_a, 1e-6, 1e6, "number > 0 [A]");
  p.torque_constant_nm_per_a = f("kt", p.torque_constant_nm_per_a, 1e-6, 1e3, "number > 0 [N m/A]");
  p.bus_voltage_v = f("bus_voltage", p.bus_voltage_v, 1.0, 1000.0, "number 1..1000 [V]");
  opts.finish();
  DcMotorParams motor = spec.motor;
  motor.torque_limit = spec.torque_limit_nm.value_or(std::numeric_limits<double>::infinity());
  validate(motor);
  return std::make_unique<SimulatedOdriveAxis>(p, motor, spec.position_rad);
}

}  // namespace servoloop::sim
