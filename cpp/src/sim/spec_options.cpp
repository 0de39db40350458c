#include "spec_options.hpp"

#include <algorithm>

#include "servoloop/core/error.hpp"
#include "servoloop/core/parse_number.hpp"

namespace servoloop::sim {

SpecOptions::SpecOptions(const MotorSpec& spec) : spec_(spec) {}

const std::string* SpecOptions::find(std::string_view key) {
  if (std::find(known_.begin(), known_.end(), key) == known_.end()) known_.emplace_back(key);
  const std::string* found = nullptr;
  for (const auto& [k, v] : spec_.options) {
    if (k == key) found = &v;  // the last one given wins, as on a command line
  }
  return found;
}

bool SpecOptions::has(std::string_view key) { return find(key) != nullptr; }

void SpecOptions::bad(std::string_view key, std::string_view value, std::string_view accepted) const {
  throw ConfigError("--motor '" + spec_.text + "': " + std::string(key) + "=" + std::string(value) +
                    " is invalid (accepted: " + std::string(accepted) + ")");
}

double SpecOptions::number(std::string_view key, double fallback, double lo, double hi, std::string_view accepted) {
  const std::string* s = find(key);
  if (!s) return fallback;
  const auto v = parse_double(*s);
  if (!v || *v < lo || *v > hi) bad(key, *s, accepted);
  return *v;
}

long long SpecOptions::integer(std::string_view key, long long fallback, long long lo, long long hi,
                               std::string_view accepted) {
  const std::string* s = find(key);
  if (!s) return fallback;
  const auto v = parse_integer(*s, IntegerSyntax::kDecimalOrHex);
  if (!v || *v < lo || *v > hi) bad(key, *s, accepted);
  return *v;
}

std::string SpecOptions::text(std::string_view key, std::string fallback) {
  const std::string* s = find(key);
  return s ? *s : fallback;
}

void SpecOptions::finish() const {
  for (const auto& [k, v] : spec_.options) {
    if (std::find(known_.begin(), known_.end(), k) != known_.end()) continue;
    std::string accepted;
    for (const auto& name : known_) accepted += (accepted.empty() ? "" : ", ") + name;
    throw ConfigError("--motor '" + spec_.text + "': unknown key '" + k + "' for protocol " + spec_.protocol +
                      " (accepted: the common keys and " + (accepted.empty() ? std::string("none") : accepted) + ")");
  }
}

}  // namespace servoloop::sim
