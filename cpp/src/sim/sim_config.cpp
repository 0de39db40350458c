#include "servoloop/sim/sim_config.hpp"

#include <charconv>
#include <cmath>
#include <cstdio>
#include <optional>

#include "servoloop/core/error.hpp"
#include "servoloop/drivers/mit_codec.hpp"

namespace servoloop::sim {

namespace {

namespace mit = drivers::mit;

constexpr std::string_view kKeys =
    "id, model, inertia, gear, load_inertia, viscous, coulomb, torque_limit, timeout_ms, position, "
    "reply_id, reply_len, temperature";

// Plant defaults of a motor given on the command line: a light joint with a little friction.
constexpr double kDefaultInertia = 1e-3;       // [kg m^2]
constexpr double kDefaultLoadInertia = 1e-2;   // [kg m^2]
constexpr double kDefaultViscous = 0.05;       // [N m s/rad]
constexpr double kDefaultCoulomb = 0.05;       // [N m]

[[noreturn]] void bad(std::string_view spec, std::string_view key, std::string_view value,
                      std::string_view accepted) {
  throw ConfigError("--motor '" + std::string(spec) + "': " + std::string(key) + "=" + std::string(value) +
                    " is invalid (accepted: " + std::string(accepted) + ")");
}

std::optional<double> to_double(std::string_view s) {
  double v = 0.0;
  const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  if (ec != std::errc{} || end != s.data() + s.size() || !std::isfinite(v)) return std::nullopt;
  return v;
}

std::optional<long long> to_int(std::string_view s) {
  long long v = 0;
  int base = 10;
  if (s.size() > 2 && s[0] == '0' && (s[1] == 'x' || s[1] == 'X')) {
    s.remove_prefix(2);
    base = 16;
  }
  const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), v, base);
  if (s.empty() || ec != std::errc{} || end != s.data() + s.size()) return std::nullopt;
  return v;
}

std::string model_list() {
  std::string out;
  for (const auto name : mit::known_models()) {
    if (!out.empty()) out += ", ";
    out += name;
  }
  return out;
}

struct Parser {
  std::string_view spec;
  MotorSpec out;
  bool have_id = false;
  std::optional<double> torque_limit;

  double number(std::string_view key, std::string_view value, double lo, std::string_view accepted) {
    const auto v = to_double(value);
    if (!v || *v < lo) bad(spec, key, value, accepted);
    return *v;
  }

  long long integer(std::string_view key, std::string_view value, long long lo, long long hi,
                    std::string_view accepted) {
    const auto v = to_int(value);
    if (!v || *v < lo || *v > hi) bad(spec, key, value, accepted);
    return *v;
  }

  void set(std::string_view key, std::string_view value) {
    if (key == "id") {
      out.drive.node_id = static_cast<std::uint32_t>(integer(key, value, 1, 255, "integer 1..255"));
      have_id = true;
    } else if (key == "model") {
      if (!mit::model_limits(value)) bad(spec, key, value, model_list());
      out.model = std::string(value);
    } else if (key == "inertia") {
      out.motor.rotor_inertia = number(key, value, 0.0, "number >= 0 [kg m^2], rotor side");
    } else if (key == "gear") {
      out.motor.gear_ratio = number(key, value, 1e-9, "number > 0");
    } else if (key == "load_inertia") {
      out.motor.load_inertia = number(key, value, 0.0, "number >= 0 [kg m^2]");
    } else if (key == "viscous") {
      out.motor.viscous = number(key, value, 0.0, "number >= 0 [N m s/rad]");
    } else if (key == "coulomb") {
      out.motor.coulomb = number(key, value, 0.0, "number >= 0 [N m]");
    } else if (key == "torque_limit") {
      torque_limit = number(key, value, 1e-9, "number > 0 [N m]");
    } else if (key == "timeout_ms") {
      out.drive.timeout_ns = static_cast<std::int64_t>(
          std::llround(number(key, value, 0.0, "number >= 0 [ms], 0 disables the timeout") * 1e6));
    } else if (key == "position") {
      out.position_rad = number(key, value, -1e9, "number [rad]");
    } else if (key == "reply_id") {
      out.drive.reply_can_id = static_cast<std::uint32_t>(integer(key, value, 0, 0x7FF, "integer 0..0x7FF"));
    } else if (key == "reply_len") {
      const auto len = integer(key, value, 6, 8, "6 or 8");
      if (len == 7) bad(spec, key, value, "6 or 8");
      out.drive.reply_format = len == 6 ? mit::MitReplyFormat::kShort6 : mit::MitReplyFormat::kLong8;
    } else if (key == "temperature") {
      out.drive.temperature_c = static_cast<int>(integer(key, value, -128, 127, "integer -128..127 [deg C]"));
    } else {
      throw ConfigError("--motor '" + std::string(spec) + "': unknown key '" + std::string(key) +
                        "' (accepted: " + std::string(kKeys) + ")");
    }
  }
};

void append_number(std::string& s, double v) {
  if (!std::isfinite(v)) {
    s += "null";
    return;
  }
  char buf[32];
  const int n = std::snprintf(buf, sizeof buf, "%.17g", v);
  s.append(buf, static_cast<std::size_t>(n));
}

void append_counter(std::string& s, std::string_view name, std::uint64_t v, bool first = false) {
  if (!first) s += ',';
  s += '"';
  s += name;
  s += "\":";
  s += std::to_string(v);
}

void append_field(std::string& s, std::string_view name, double v) {
  s += ",\"";
  s += name;
  s += "\":";
  append_number(s, v);
}

void append_drive(std::string& s, const SimulatedMitDrive& d, std::string_view model) {
  s += "{\"id\":" + std::to_string(d.params().node_id) + ",\"model\":\"" + std::string(model) + "\"";
  s += std::string(",\"enabled\":") + (d.enabled() ? "true" : "false");
  s += std::string(",\"timed_out\":") + (d.timed_out() ? "true" : "false");
  append_field(s, "position", d.position_rad());
  append_field(s, "velocity", d.velocity_rad_s());
  append_field(s, "torque", d.torque_nm());
  const auto& c = d.counters();
  s += ",\"counters\":{";
  append_counter(s, "rx", c.rx_frames, true);
  append_counter(s, "tx", c.tx_frames);
  append_counter(s, "malformed", c.malformed);
  append_counter(s, "commands", c.commands);
  append_counter(s, "enters", c.enters);
  append_counter(s, "exits", c.exits);
  append_counter(s, "zeros", c.zeros);
  append_counter(s, "timeouts", c.timeouts);
  s += "}}";
}

}  // namespace

std::string_view motor_spec_keys() noexcept { return kKeys; }

MotorSpec parse_motor_spec(std::string_view spec) {
  Parser p{spec, {}, false, std::nullopt};
  p.out.motor = DcMotorParams{kDefaultInertia, 1.0, kDefaultLoadInertia, kDefaultViscous, kDefaultCoulomb, 0.0};
  std::string_view rest = spec;
  while (!rest.empty()) {
    const auto comma = rest.find(',');
    const std::string_view item = rest.substr(0, comma);
    rest = comma == std::string_view::npos ? std::string_view{} : rest.substr(comma + 1);
    const auto eq = item.find('=');
    if (eq == std::string_view::npos || eq == 0) {
      throw ConfigError("--motor '" + std::string(spec) + "': '" + std::string(item) +
                        "' is not key=value (accepted keys: " + std::string(kKeys) + ")");
    }
    p.set(item.substr(0, eq), item.substr(eq + 1));
  }
  if (!p.have_id) {
    throw ConfigError("--motor '" + std::string(spec) + "': id is missing (accepted: id=1..255)");
  }
  p.out.drive.limits = *drivers::mit::model_limits(p.out.model);
  p.out.motor.torque_limit = p.torque_limit.value_or(p.out.drive.limits.t_max);
  validate(p.out.motor);
  validate(p.out.drive);
  return p.out;
}

std::string state_json(const SimRunner& runner, std::span<const MotorSpec> specs, std::string_view event) {
  std::string s = "{\"event\":\"" + std::string(event) + "\"";
  append_field(s, "sim_time_s", static_cast<double>(runner.sim_time_ns()) * 1e-9);
  const auto& c = runner.counters();
  s += ",\"runner\":{";
  append_counter(s, "rx", c.rx_frames, true);
  append_counter(s, "tx", c.tx_frames);
  append_counter(s, "tx_failed", c.tx_failed);
  append_counter(s, "unclaimed", c.unclaimed);
  append_counter(s, "substeps", c.substeps);
  append_counter(s, "stalls", c.stalls);
  append_field(s, "dropped_s", static_cast<double>(c.dropped_ns) * 1e-9);
  s += "},\"motors\":[";
  for (std::size_t i = 0; i < runner.drive_count(); ++i) {
    if (i > 0) s += ',';
    append_drive(s, runner.drive(i), i < specs.size() ? std::string_view(specs[i].model) : "?");
  }
  s += "]}";
  return s;
}

}  // namespace servoloop::sim
