#pragma once
// Two kinds of malformed text that toml++ 3.3.0 (Debian 12's) does not refuse cleanly, found by
// the config fuzzer (docs/fuzzing.md): a non-ASCII character outside a string or a comment
// reaches unreachable code in its whitespace test (undefined behaviour), and so does one after a
// quote glued to a bare value ("8\"é\"", which opens no string); a table header with no
// key after its '[' ("[", "[[=", "[[[a]]]") fails an assertion in parse_key, and a '}' or a
// control character (vertical tab, form feed, a lone carriage return) where an array expects a
// value fails one in parse_value (an abort, or an assumption the optimizer trusts;
// marzer/tomlplusplus#301). All are invalid TOML 1.0, so the loader refuses them itself before
// toml++ reads the text.
#include <cstddef>
#include <optional>
#include <string>
#include <string_view>

namespace servoloop::daemon::detail {

struct TomlGuardFinding {
  std::size_t line = 1;    ///< 1-based
  std::size_t column = 1;  ///< 1-based, in bytes
  std::string message;
};

/// The first such flaw in `text`, if any.
std::optional<TomlGuardFinding> toml_guard(std::string_view text);

}  // namespace servoloop::daemon::detail
