#pragma once
// Text helpers shared by the config validator's messages and its generated reference.
#include <cstdint>
#include <span>
#include <string>
#include <string_view>

namespace servoloop::daemon::detail {

/// Shortest text that reads back as `value` ("1000", "0.002", "inf", "-12.5").
std::string format_number(double value);

/// `value` as TOML writes a float: like format_number, with ".0" when it would read as an integer.
std::string format_float(double value);

/// A file mode as its four octal digits ("0660").
std::string octal_mode(std::uint32_t mode);

/// `text` as a TOML basic string, escaped and truncated to a readable length.
std::string quote(std::string_view text);

/// `key` as it appears in a dotted key path: bare when it can be, quoted otherwise.
std::string path_component(std::string_view key);

/// `parent.key` with `key` quoted if it needs to be; `key` alone when parent is empty.
std::string join_path(std::string_view parent, std::string_view key);

/// The candidate most plausibly meant by a misspelt `word` (typo, case, prefix), or empty.
std::string_view closest_match(std::string_view word, std::span<const std::string_view> candidates);

/// `"a", "b", "c"` (quoted) or `a, b, c` (bare), in the given order.
std::string join_list(std::span<const std::string_view> items, bool quoted);

/// As join_list, with `last_word` before the last item: `a, b and c`, `"a" or "b"`.
std::string join_words(std::span<const std::string_view> items, bool quoted, std::string_view last_word);

}  // namespace servoloop::daemon::detail
