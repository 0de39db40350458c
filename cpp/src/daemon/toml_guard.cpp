#include "daemon/toml_guard.hpp"

#include <cctype>
#include <cstdio>

namespace servoloop::daemon::detail {

namespace {

bool starts_key(char c) {
  return std::isalnum(static_cast<unsigned char>(c)) != 0 || c == '_' || c == '-' || c == '"' || c == '\'';
}

// Walks the text as TOML's lexer would, keeping only what the two checks need: whether a byte is
// inside a string or a comment, and whether a '[' opens a table header (at the start of a line,
// outside any array or inline table) or an array.
class Scanner {
 public:
  explicit Scanner(std::string_view text) : t_(text) {}

  std::optional<TomlGuardFinding> run() {
    while (i_ < t_.size()) {
      const char c = t_[i_];
      if (c == '\n') {
        newline();
        continue;
      }
      if (c == '#') {
        while (i_ < t_.size() && t_[i_] != '\n') ++i_;
        continue;
      }
      if (c == '"' || c == '\'') {
        if (auto f = glued_quote()) return f;
        skip_string(c);
        at_line_start_ = false;
        continue;
      }
      if (auto f = stray_byte(c)) return f;
      if (c == '[' && open_.empty() && at_line_start_) {
        if (auto f = header()) return f;
        continue;
      }
      if (c == '[' || c == '{') open_.push_back(c);
      if ((c == ']' || c == '}') && !open_.empty()) {
        if ((c == '}') != (open_.back() == '{')) {
          return finding(std::string("'") + c + "' closes " + (open_.back() == '[' ? "an array" : "an inline table") +
                         " (expected '" + (open_.back() == '[' ? ']' : '}') + "')");
        }
        open_.pop_back();
      }
      if (c != ' ' && c != '\t' && c != '\r') at_line_start_ = false;
      ++i_;
    }
    return std::nullopt;
  }

 private:
  std::string_view t_;
  std::size_t i_ = 0, line_ = 1, line_begin_ = 0;
  std::string open_;  // the arrays ('[') and inline tables ('{') the scan is in, innermost last
  bool at_line_start_ = true;

  void newline() {
    ++i_;
    ++line_;
    line_begin_ = i_;
    at_line_start_ = true;
  }

  TomlGuardFinding finding(const std::string& message) const { return {line_, i_ - line_begin_ + 1, message}; }

  // Outside strings and comments TOML allows ASCII only, and of the control characters tab, line
  // feed and a carriage return before one.
  std::optional<TomlGuardFinding> stray_byte(char c) const {
    const auto u = static_cast<unsigned char>(c);
    if (u >= 0x80) return finding("a non-ASCII character outside a string or a comment (TOML allows them only there)");
    const bool crlf = c == '\r' && i_ + 1 < t_.size() && t_[i_ + 1] == '\n';
    if ((u < 0x20 && c != '\t' && !crlf) || u == 0x7F) {
      char code[8];
      std::snprintf(code, sizeof code, "U+%04X", static_cast<unsigned>(u));
      return finding(std::string("a control character (") + code + ") outside a string or a comment");
    }
    return std::nullopt;
  }

  bool looking_at(std::string_view s) const { return t_.substr(i_, s.size()) == s; }

  // A quote right after a bare key or value ("8\"", "key'") opens no string in TOML: toml++
  // reads on through what follows as part of the bare token, non-ASCII bytes included, so what
  // this scan would take for a string's inside is checked by toml++'s unsafe whitespace test.
  // Valid TOML never has one (a dotted key's quote follows the '.').
  std::optional<TomlGuardFinding> glued_quote() const {
    if (i_ == 0) return std::nullopt;
    const char before = t_[i_ - 1];
    const bool bare = std::isalnum(static_cast<unsigned char>(before)) != 0 || before == '_' || before == '-' ||
                      before == '+' || before == ':';
    if (!bare) return std::nullopt;
    return finding(std::string("a quote right after a bare key or value (") + before + t_[i_] +
                   "): a string starts after '=', '[', '{', ',' or '.'");
  }

  // A string from its opening quote to past its closing one; a one-line string also ends at the
  // end of its line (toml++ reports it unterminated).
  void skip_string(char quote) {
    const std::string triple(3, quote);
    const bool multi_line = looking_at(triple);
    i_ += multi_line ? 3 : 1;
    while (i_ < t_.size()) {
      if (multi_line && looking_at(triple)) {
        i_ += 3;
        return;
      }
      const char c = t_[i_];
      if (c == '\n') {
        if (!multi_line) return;
        newline();
        continue;
      }
      if (c == '\\' && quote == '"') {
        i_ += 2;  // an escape: the next byte is not a closing quote
        continue;
      }
      ++i_;
      if (!multi_line && c == quote) return;
    }
  }

  // "[" or "[[", blanks, then a key (or the "]" toml++ refuses as an empty key itself).
  std::optional<TomlGuardFinding> header() {
    ++i_;
    if (i_ < t_.size() && t_[i_] == '[') ++i_;
    while (i_ < t_.size() && (t_[i_] == ' ' || t_[i_] == '\t')) ++i_;
    if (i_ >= t_.size() || !(starts_key(t_[i_]) || t_[i_] == ']')) {
      return finding("a table header needs a key after its '[' (e.g. [joints.shoulder])");
    }
    at_line_start_ = false;
    // The rest of the header: its key (strings included) up to the closing brackets.
    while (i_ < t_.size() && t_[i_] != '\n' && t_[i_] != '#') {
      if (t_[i_] == '"' || t_[i_] == '\'') {
        if (auto f = glued_quote()) return f;
        skip_string(t_[i_]);
        continue;
      }
      if (auto f = stray_byte(t_[i_])) return f;
      ++i_;
    }
    return std::nullopt;
  }
};

}  // namespace

std::optional<TomlGuardFinding> toml_guard(std::string_view text) { return Scanner(text).run(); }

}  // namespace servoloop::daemon::detail
