#include "servoloop/sim/cia402_spec.hpp"

#include <cmath>
#include <cstdint>
#include <numeric>
#include <string>
#include <string_view>

#include "servoloop/sim/simulated_cia402_drive.hpp"
#include "spec_options.hpp"

namespace servoloop::sim {

namespace co = drivers::canopen;

namespace {

// The name of a gain the spec gives under either its own key or its former CSP-law key (which
// keeps its old meaning), or key when it gives neither; both at once is an error.
const char* gain_key(SpecOptions& opts, const char* key, const char* former) {
  if (!opts.has(former)) return key;
  if (opts.has(key)) opts.bad(former, opts.text(former, ""), std::string("either ") + key + " or " + former + ", not both");
  return former;
}

// The cascade's gains. The former CSP law tau = kp (p_target - p) + kd (v_offset - v) is the
// cascade's proportional part, so kd is the velocity gain kv and kp is kv * pos_gain.
void read_cascade(SpecOptions& opts, SimulatedCia402DriveParams& p) {
  const char* kv = gain_key(opts, "kv", "kd");
  p.kv_nm_s_per_rad = opts.number(kv, p.kv_nm_s_per_rad, 0.0, 1e6, "number 0..1e6 [N m s/rad]");
  if (gain_key(opts, "pos_gain", "kp") == std::string_view("kp")) {
    const double kp = opts.number("kp", 0.0, 0.0, 1e6, "number 0..1e6 [N m/rad]");
    if (p.kv_nm_s_per_rad <= 0.0) opts.bad("kp", opts.text("kp", ""), "kp only with kv (or kd) > 0: pos_gain = kp / kv");
    p.position_gain_per_s = kp / p.kv_nm_s_per_rad;
  } else {
    p.position_gain_per_s = opts.number("pos_gain", p.position_gain_per_s, 0.0, 1e6, "number 0..1e6 [1/s]");
  }
  p.velocity_integral_time_s =
      opts.number("tn_ms", p.velocity_integral_time_s * 1e3, 0.0, 1e6, "number 0..1e6 [ms], 0 = no integral action") * 1e-3;
}

}  // namespace

std::unique_ptr<SimulatedDrive> make_simulated_cia402(const MotorSpec& spec) {
  SpecOptions opts(spec);
  if (!spec.model.empty() && spec.model != "generic") opts.bad("model", spec.model, "generic (the default)");
  if (!co::is_valid_node_id(spec.node_id)) opts.bad("id", std::to_string(spec.node_id), "integer 1..127");
  SimulatedCia402DriveParams p;
  p.node_id = static_cast<std::uint8_t>(spec.node_id);
  p.encoder_increments = static_cast<std::uint32_t>(
      opts.integer("increments", p.encoder_increments, 1, 0x7FFFFFFF, "integer 1..2^31-1 [increments per motor revolution]"));
  p.rated_torque_mnm = static_cast<std::uint32_t>(
      opts.integer("rated_torque_mnm", p.rated_torque_mnm, 1, 0x7FFFFFFF, "integer 1..2^31-1 [mN m, motor side]"));
  p.max_torque_per_mille = static_cast<std::uint16_t>(
      opts.integer("max_torque", p.max_torque_per_mille, 0, 32767, "integer 0..32767 [per mille of rated torque]"));
  p.heartbeat_ms = static_cast<std::uint16_t>(
      opts.integer("heartbeat_ms", 100, 0, 65535, "integer 0..65535 [ms], 0 = no heartbeat"));
  const long long window = opts.integer("following_error", p.following_error_window, 0, 0x7FFFFFFF,
                                        "integer 0..2^31-1 [increments], 0 = off");
  p.following_error_window = window == 0 ? 0xFFFFFFFFU : static_cast<std::uint32_t>(window);
  p.command_timeout_ns = static_cast<std::int64_t>(std::llround(
      opts.number("timeout_ms", static_cast<double>(p.command_timeout_ns) * 1e-6, 0.0, 1e6,
                  "number 0..1e6 [ms], 0 disables the command timeout") * 1e6));
  read_cascade(opts, p);
  opts.finish();
  // The plant's gear is the dictionary's 6091h, to 1/1000 of a turn, as a reduced fraction.
  const auto motor_revs = static_cast<std::uint32_t>(std::llround(spec.motor.gear_ratio * 1000.0));
  if (motor_revs == 0) opts.bad("gear", std::to_string(spec.motor.gear_ratio), "number >= 0.001");
  const std::uint32_t common = std::gcd(motor_revs, 1000U);
  p.gear_motor_revs = motor_revs / common;
  p.gear_shaft_revs = 1000U / common;
  DcMotorParams motor = spec.motor;
  motor.torque_limit = spec.torque_limit_nm.value_or(static_cast<double>(p.max_torque_per_mille) / 1000.0 *
                                                     static_cast<double>(p.rated_torque_mnm) / 1000.0 *
                                                     spec.motor.gear_ratio);
  validate(motor);
  return std::make_unique<SimulatedCia402Drive>(p, motor, spec.position_rad);
}

}  // namespace servoloop::sim
