#pragma once
// Text to number for command lines and specs: the whole text or nothing, in the C locale
// (std::from_chars), so "1.5x", "", " 2" and "nan" are errors rather than a silent prefix or 0.
// Callers check the range and word the error (key, value, what is accepted).
#include <charconv>
#include <cmath>
#include <cstdint>
#include <optional>
#include <string_view>
#include <system_error>

namespace servoloop {

/// The integer spellings parse_integer() accepts.
enum class IntegerSyntax : std::uint8_t {
  kDecimal,       ///< [-]digits
  kDecimalOrHex,  ///< [-]digits, or 0x / 0X followed by hex digits (CAN ids, node ids)
};

/// All of text as a finite double (from_chars syntax: no leading '+' or spaces); nullopt
/// otherwise, also for inf, nan and out-of-range values.
inline std::optional<double> parse_double(std::string_view text) noexcept {
  double v = 0.0;
  const auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), v);
  if (text.empty() || ec != std::errc{} || end != text.data() + text.size() || !std::isfinite(v)) {
    return std::nullopt;
  }
  return v;
}

/// All of text as an integer in the given syntax; nullopt otherwise, also when it does not fit
/// a long long.
inline std::optional<long long> parse_integer(std::string_view text,
                                              IntegerSyntax syntax = IntegerSyntax::kDecimal) noexcept {
  int base = 10;
  if (syntax == IntegerSyntax::kDecimalOrHex && text.size() > 2 && text[0] == '0' &&
      (text[1] == 'x' || text[1] == 'X')) {
    text.remove_prefix(2);
    base = 16;
  }
  long long v = 0;
  const auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), v, base);
  if (text.empty() || ec != std::errc{} || end != text.data() + text.size()) return std::nullopt;
  return v;
}

}  // namespace servoloop
