#include "servoloop/sim/mit_spec.hpp"

#include <cmath>
#include <string>

#include "servoloop/sim/simulated_mit_drive.hpp"
#include "spec_options.hpp"

namespace servoloop::sim {

namespace mit = drivers::mit;

namespace {

std::string mit_model_list() {
  std::string out;
  for (const auto name : mit::known_models()) {
    if (!out.empty()) out += ", ";
    out += name;
  }
  return out;
}

std::unique_ptr<SimulatedDrive> make_mit_drive(const MotorSpec& spec, RobotPlant* robot, std::size_t joint) {
  SpecOptions opts(spec);
  const std::string model = spec.model.empty() ? std::string(kDefaultSimMitModel) : spec.model;
  const auto limits = mit::model_limits(model);
  if (!limits) opts.bad("model", model, mit_model_list());
  if (spec.node_id < 1 || spec.node_id > 0xFF) opts.bad("id", std::to_string(spec.node_id), "integer 1..255");
  SimulatedMitDriveParams p;
  p.node_id = spec.node_id;
  p.limits = *limits;
  p.timeout_ns = static_cast<std::int64_t>(std::llround(
      opts.number("timeout_ms", static_cast<double>(kDefaultMitTimeoutNs) * 1e-6, 0.0, 1e6,
                  "number 0..1e6 [ms], 0 disables the timeout") * 1e6));
  p.reply_can_id = static_cast<std::uint32_t>(
      opts.integer("reply_id", mit::kDefaultReplyId, 0, can::kMaxStandardId, "integer 0..0x7FF"));
  const long long len = opts.integer("reply_len", 8, 6, 8, "6 or 8");
  if (len == 7) opts.bad("reply_len", "7", "6 or 8");
  p.reply_format = len == 6 ? mit::MitReplyFormat::kShort6 : mit::MitReplyFormat::kLong8;
  p.temperature_c = static_cast<int>(opts.integer("temperature", 25, -128, 127, "integer -128..127 [deg C]"));
  opts.finish();
  DcMotorParams motor = spec.motor;
  motor.torque_limit = spec.torque_limit_nm.value_or(limits->t_max);
  validate(motor);
  if (robot) return std::make_unique<SimulatedMitDrive>(p, *robot, joint);
  return std::make_unique<SimulatedMitDrive>(p, motor, spec.position_rad);
}

}  // namespace

std::unique_ptr<SimulatedDrive> make_simulated_mit_drive(const MotorSpec& spec) {
  return make_mit_drive(spec, nullptr, 0);
}

std::unique_ptr<SimulatedDrive> make_simulated_mit_drive(const MotorSpec& spec, RobotPlant& robot, std::size_t joint) {
  return make_mit_drive(spec, &robot, joint);
}

}  // namespace servoloop::sim
