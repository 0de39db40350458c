#include "daemon/toml_guard.hpp"

#include <cctype>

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
        skip_string(c);
        at_line_start_ = false;
        continue;
      }
      if (static_cast<unsigned char>(c) >= 0x80) {
        return finding("a non-ASCII character outside a string or a comment (TOML allows them only there)");
      }
      if (c == '[' && depth_ == 0 && at_line_start_) {
        if (auto f = header()) return f;
        continue;
      }
      if (c == '[' || c == '{') ++depth_;
      if ((c == ']' || c == '}') && depth_ > 0) --depth_;
      if (c != ' ' && c != '\t' && c != '\r') at_line_start_ = false;
      ++i_;
    }
    return std::nullopt;
  }

 private:
  std::string_view t_;
  std::size_t i_ = 0, line_ = 1, line_begin_ = 0;
  int depth_ = 0;
  bool at_line_start_ = true;

  void newline() {
    ++i_;
    ++line_;
    line_begin_ = i_;
    at_line_start_ = true;
  }

  TomlGuardFinding finding(const std::string& message) const { return {line_, i_ - line_begin_ + 1, message}; }

  bool looking_at(std::string_view s) const { return t_.substr(i_, s.size()) == s; }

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
        skip_string(t_[i_]);
        continue;
      }
      if (static_cast<unsigned char>(t_[i_]) >= 0x80) {
        return finding("a non-ASCII character outside a string or a comment (TOML allows them only there)");
      }
      ++i_;
    }
    return std::nullopt;
  }
};

}  // namespace

std::optional<TomlGuardFinding> toml_guard(std::string_view text) { return Scanner(text).run(); }

}  // namespace servoloop::daemon::detail
