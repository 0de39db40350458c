#pragma once
// Small JSON writers for the simulator's state line (names and numbers only; no escaping needed).
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <string>
#include <string_view>

namespace servoloop::sim {

/// v with 17 significant digits, or null when not finite (JSON has no NaN).
inline void append_number(std::string& s, double v) {
  if (!std::isfinite(v)) {
    s += "null";
    return;
  }
  char buf[32];
  const int n = std::snprintf(buf, sizeof buf, "%.17g", v);
  s.append(buf, static_cast<std::size_t>(n));
}

/// "name":v, preceded by a comma unless first.
inline void append_counter(std::string& s, std::string_view name, std::uint64_t v, bool first = false) {
  if (!first) s += ',';
  s += '"';
  s += name;
  s += "\":";
  s += std::to_string(v);
}

/// ,"name":v
inline void append_field(std::string& s, std::string_view name, double v) {
  s += ",\"";
  s += name;
  s += "\":";
  append_number(s, v);
}

}  // namespace servoloop::sim
