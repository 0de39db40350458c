#pragma once
// Parameter checks shared by the filters, limiters, trajectories and feedforward: each throws
// ConfigError saying which object, which field, the value, and what would be accepted.
#include <cmath>
#include <sstream>
#include <string>
#include <string_view>

#include "servoloop/core/error.hpp"

namespace servoloop::control::detail {

[[noreturn]] inline void fail(std::string_view who, std::string_view field, double value,
                              std::string_view rule) {
  std::ostringstream os;
  os.precision(17);
  os << who << ": " << field << " = " << value << ": " << rule;
  throw ConfigError(os.str());
}

inline void require_finite(std::string_view who, std::string_view field, double value) {
  if (!std::isfinite(value)) fail(who, field, value, "must be finite");
}

/// value > 0 and finite (or +inf when allowed).
inline void require_positive(std::string_view who, std::string_view field, double value,
                             bool infinity_allowed = false) {
  const bool ok = value > 0.0 && (std::isfinite(value) || infinity_allowed);
  if (!ok) {
    fail(who, field, value, infinity_allowed ? "must be > 0 (+inf for no limit)"
                                             : "must be finite and > 0");
  }
}

}  // namespace servoloop::control::detail
