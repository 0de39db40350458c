#include "daemon/config_text.hpp"

#include <algorithm>
#include <array>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstddef>
#include <limits>
#include <vector>

namespace servoloop::daemon::detail {
namespace {

constexpr std::size_t kMaxQuoted = 60;  // longer strings are noise in a one-line message

char lower(char c) { return static_cast<char>(std::tolower(static_cast<unsigned char>(c))); }

bool is_bare_key_char(char c) {
  return std::isalnum(static_cast<unsigned char>(c)) != 0 || c == '_' || c == '-';
}

// Optimal string alignment distance, case-insensitive: a transposition counts as one typo.
std::size_t typo_distance(std::string_view a, std::string_view b) {
  const std::size_t n = a.size();
  const std::size_t m = b.size();
  std::vector<std::size_t> d((n + 1) * (m + 1));
  auto at = [m1 = m + 1, &d](std::size_t i, std::size_t j) -> std::size_t& { return d[i * m1 + j]; };
  for (std::size_t i = 0; i <= n; ++i) at(i, 0) = i;
  for (std::size_t j = 0; j <= m; ++j) at(0, j) = j;
  for (std::size_t i = 1; i <= n; ++i) {
    for (std::size_t j = 1; j <= m; ++j) {
      const std::size_t cost = lower(a[i - 1]) == lower(b[j - 1]) ? 0 : 1;
      at(i, j) = std::min({at(i - 1, j) + 1, at(i, j - 1) + 1, at(i - 1, j - 1) + cost});
      if (i > 1 && j > 1 && lower(a[i - 1]) == lower(b[j - 2]) && lower(a[i - 2]) == lower(b[j - 1])) {
        at(i, j) = std::min(at(i, j), at(i - 2, j - 2) + 1);
      }
    }
  }
  return at(n, m);
}

bool starts_with_ci(std::string_view text, std::string_view prefix) {
  return prefix.size() <= text.size() &&
         std::equal(prefix.begin(), prefix.end(), text.begin(),
                    [](char x, char y) { return lower(x) == lower(y); });
}

}  // namespace

std::string format_number(double value) {
  if (std::isnan(value)) return "nan";
  if (std::isinf(value)) return value > 0 ? "inf" : "-inf";
  // Fixed notation reads best ("100000", not "1e+05"); fall back to the shortest form when the
  // fixed one would be long (1e300) or does not fit.
  constexpr std::size_t kMaxFixed = 24;
  std::array<char, 400> buffer{};
  char* const first = buffer.data();
  char* const last = first + buffer.size();
  const auto fixed = std::to_chars(first, last, value, std::chars_format::fixed);
  if (fixed.ec == std::errc() && static_cast<std::size_t>(fixed.ptr - first) <= kMaxFixed) {
    return std::string(first, fixed.ptr);
  }
  const auto shortest = std::to_chars(first, last, value);
  return std::string(first, shortest.ptr);
}

std::string format_float(double value) {
  std::string out = format_number(value);
  if (out.find_first_of(".eni") == std::string::npos) out += ".0";  // e: exponent, n/i: nan, inf
  return out;
}

std::string octal_mode(std::uint32_t mode) {
  constexpr int kDigits = 4;
  std::array<char, kDigits> digits{};
  for (int i = kDigits - 1; i >= 0; --i, mode >>= 3) digits[static_cast<std::size_t>(i)] = static_cast<char>('0' + (mode & 07));
  return std::string(digits.begin(), digits.end());
}

std::string quote(std::string_view text) {
  std::string out = "\"";
  for (std::size_t i = 0; i < text.size(); ++i) {
    if (i == kMaxQuoted) {
      out += "...";
      break;
    }
    const char c = text[i];
    if (c == '"' || c == '\\') {
      out += '\\';
      out += c;
    } else if (static_cast<unsigned char>(c) < 0x20 || c == 0x7f) {
      constexpr std::string_view kHex = "0123456789ABCDEF";
      const auto u = static_cast<unsigned char>(c);
      out += "\\u00";
      out += kHex[u >> 4];
      out += kHex[u & 0xF];
    } else {
      out += c;
    }
  }
  out += '"';
  return out;
}

std::string path_component(std::string_view key) {
  const bool bare = !key.empty() && std::all_of(key.begin(), key.end(), is_bare_key_char);
  return bare ? std::string(key) : quote(key);
}

std::string join_path(std::string_view parent, std::string_view key) {
  if (parent.empty()) return path_component(key);
  std::string out(parent);
  out += '.';
  out += path_component(key);
  return out;
}

std::string_view closest_match(std::string_view word, std::span<const std::string_view> candidates) {
  if (word.empty()) return {};
  // Allow about one typo per four characters: "kpp" -> "kp", "intergal_limit" -> "integral_limit".
  const std::size_t allowed = word.size() <= 4 ? 1 : word.size() <= 8 ? 2 : 3;
  constexpr std::size_t kMinPrefix = 3;  // "rate" -> "rate_hz", but "b" suggests nothing
  std::string_view best;
  std::size_t best_distance = std::numeric_limits<std::size_t>::max();
  for (const std::string_view candidate : candidates) {
    const std::size_t distance = typo_distance(word, candidate);
    const bool prefix = std::min(word.size(), candidate.size()) >= kMinPrefix &&
                        (starts_with_ci(candidate, word) || starts_with_ci(word, candidate));
    if ((distance <= allowed || prefix) && distance < best_distance) {
      best = candidate;
      best_distance = distance;
    }
  }
  return best;
}

std::string join_words(std::span<const std::string_view> items, bool quoted, std::string_view last_word) {
  std::string out;
  for (std::size_t i = 0; i < items.size(); ++i) {
    if (i > 0 && i + 1 == items.size() && !last_word.empty()) {
      out.append(" ").append(last_word).append(" ");  // one append each: GCC 12 misreads "+" here (-Wrestrict)
    } else if (i > 0) {
      out.append(", ");
    }
    out += quoted ? quote(items[i]) : std::string(items[i]);
  }
  return out;
}

std::string join_list(std::span<const std::string_view> items, bool quoted) { return join_words(items, quoted, {}); }

}  // namespace servoloop::daemon::detail
