#pragma once
// SpecOptions: the protocol-specific key=value pairs of one servoloop-sim --motor spec, read by
// the protocol's factory. Every getter marks its key as known, so finish() can reject the keys
// nobody asked for and list the ones that are accepted.
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "servoloop/sim/motor_spec.hpp"

namespace servoloop::sim {

class SpecOptions {
 public:
  explicit SpecOptions(const MotorSpec& spec);

  /// True when the spec gives key.
  bool has(std::string_view key);
  /// key as a finite number in [lo, hi], or fallback when absent; ConfigError otherwise.
  double number(std::string_view key, double fallback, double lo, double hi, std::string_view accepted);
  /// key as an integer (decimal or 0x hex) in [lo, hi], or fallback when absent.
  long long integer(std::string_view key, long long fallback, long long lo, long long hi, std::string_view accepted);
  /// key as text, or fallback when absent.
  std::string text(std::string_view key, std::string fallback);
  /// Throws ConfigError for a key no getter asked for, listing every key the protocol accepts.
  void finish() const;

  /// ConfigError "--motor 'SPEC': key=value is invalid (accepted: ...)".
  [[noreturn]] void bad(std::string_view key, std::string_view value, std::string_view accepted) const;

 private:
  const std::string* find(std::string_view key);

  const MotorSpec& spec_;
  std::vector<std::string> known_;
};

}  // namespace servoloop::sim
