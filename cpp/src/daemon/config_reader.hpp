#pragma once
// The validator's machinery: a Diagnostics sink that collects every problem, and a TableReader
// that checks one TOML table against its TableSpec. config_parse.cpp reads the sections with it.
#include <Eigen/Core>
#include <algorithm>
#include <complex>
#include <concepts>
#include <cstdint>
#include <filesystem>
#include <initializer_list>
#include <map>
#include <optional>
#include <set>
#include <span>
#include <string>
#include <string_view>
#include <toml++/toml.h>
#include <tuple>
#include <utility>
#include <vector>

#include "daemon/config_schema.hpp"
#include "daemon/config_text.hpp"
#include "servoloop/daemon/config.hpp"

namespace servoloop::daemon::detail {

using Region = toml::source_region;

/// Collects errors and warnings as "SOURCE:LINE:COL: key.path: message" lines.
class Diagnostics {
 public:
  explicit Diagnostics(std::string source) : source_(std::move(source)) {}

  void error(const Region& at, std::string_view path, std::string_view message) {
    errors_.push_back(entry(at, path, message));
  }
  void warning(const Region& at, std::string_view path, std::string_view message) {
    warnings_.push_back(entry(at, path, message));
  }

  /// Throws one ConfigError with a summary line and every error in file order.
  void throw_if_errors() const;

  bool has_errors() const noexcept { return !errors_.empty(); }

  /// The warnings in file order.
  std::vector<std::string> warnings() const { return in_file_order(warnings_); }

 private:
  struct Entry {
    toml::source_position at;
    std::string text;
  };

  Entry entry(const Region& at, std::string_view path, std::string_view message) const;
  static std::vector<std::string> in_file_order(std::vector<Entry> entries);

  std::string source_;
  std::vector<Entry> errors_;
  std::vector<Entry> warnings_;
};

/// How a found value reads in a message: "integer 0", "string \"20\"", "array [3.0, -3.0]".
std::string found(const toml::node& node);

/// The value of an integer or float node as a double; nullopt for any other type.
std::optional<double> as_number(const toml::node& node);

/// "did you mean \"kp\"?" for the closest candidate, or empty.
std::string did_you_mean(std::string_view word, std::span<const std::string_view> candidates);

/// "a; b; c", skipping empty parts; after a question the next part follows with a space.
std::string join_notes(std::initializer_list<std::string> parts);

/// Where a joint took a node id, so a duplicate can point at the first use.
struct NodeUse {
  std::string joint;
  Region at;
};

/// State shared by the readers of one document.
struct Context {
  Diagnostics& diag;
  const ParseOptions& options;
  std::vector<std::string> bus_names;                 // every key of [buses], valid or not
  std::map<std::string, Region, std::less<>> bus_at;  // where each readable bus was named
  std::set<std::string, std::less<>> used_buses;
  std::map<std::pair<std::string, std::int64_t>, NodeUse> node_uses;  // (bus, node id)
  std::map<std::string, std::string, std::less<>> interface_owner;   // interface -> bus
  bool require_drive_watchdog = true;  // loop.require_drive_watchdog, read before the joints

  /// `text` as a path, relative ones resolved against options.base_dir when it is set.
  std::filesystem::path resolve(const std::string& text) const;
};

/// Reads one table against its TableSpec: unknown keys are reported on construction, each read
/// checks one key's rule and leaves the target untouched when the value is missing or wrong.
class TableReader {
 public:
  TableReader(Context& ctx, const toml::table& table, std::string path, const TableSpec& spec)
      : ctx_(ctx), table_(table), path_(std::move(path)), spec_(spec) {
    report_unknown_keys();
  }

  Context& ctx() const { return ctx_; }
  const Region& where() const { return table_.source(); }
  std::string key_path(std::string_view key) const { return join_path(path_, key); }
  const KeySpec& spec(std::string_view key) const { return key_spec(spec_, key); }
  std::span<const KeySpec> spec_keys() const { return spec_.keys; }

  /// The value of `key`, or nullptr; a missing required key is reported unless told otherwise.
  const toml::node* find(std::string_view key, bool report_missing = true) const;

  /// Reports `node` (the value of `key`) as not acceptable, with an optional note after it.
  void reject(std::string_view key, const toml::node& node, std::string_view note = {}) const;

  /// A warning at the value of `key` (or the table when it is absent).
  void warn(std::string_view key, std::string_view message) const;

  // read(): true and `out` set when the value of `key` passes its rule; else `out` untouched and
  // the problem reported (a missing optional key is not a problem).
  bool read(std::string_view key, bool& out) const;

  bool read(std::string_view key, double& out) const;

  // Schema ranges lie inside every target type used, so the cast after the check is exact.
  template <std::integral T>
  bool read(std::string_view key, T& out) const {
    const toml::node* node = find(key);
    if (node == nullptr) return false;
    const auto* i = node->as_integer();
    if (i != nullptr && in_bounds(spec(key).rule, static_cast<double>(i->get()))) {
      out = static_cast<T>(i->get());
      return true;
    }
    reject(key, *node);
    return false;
  }

  bool read(std::string_view key, std::string& out) const;

  /// A kMatrix / kMatrixOrList key of exactly rows x cols (a list is the diagonal of a square one).
  bool read_matrix(std::string_view key, Eigen::Index rows, Eigen::Index cols, Eigen::MatrixXd& out) const;

  /// A kPoles key: count poles, complex ones as [re, im] and in conjugate pairs.
  bool read_poles(std::string_view key, std::size_t count, std::vector<std::complex<double>>& out) const;

  /// A kNumberList key of exactly count finite numbers within the rule's bounds.
  bool read_numbers(std::string_view key, std::size_t count, std::vector<double>& out) const;

  /// A kNameList key: distinct strings the rule accepts, at least one.
  bool read_names(std::string_view key, std::vector<std::string>& out) const;

  /// A kChoice key into the enum whose TOML names are the rule's choices.
  template <typename E>
  bool read_choice(std::string_view key, E& out) const {
    const toml::node* node = find(key);
    if (node == nullptr) return false;
    const std::span<const std::string_view> names = spec(key).rule.choices;
    if (const auto* s = node->as_string()) {
      const auto it = std::find(names.begin(), names.end(), s->get());
      if (it != names.end()) {
        out = static_cast<E>(it - names.begin());
        return true;
      }
      reject(key, *node, did_you_mean(s->get(), names));
      return false;
    }
    reject(key, *node);
    return false;
  }

  /// A kTable / kNamedTables key; a non-table value is reported.
  const toml::table* read_table(std::string_view key, bool report_missing = true) const;

  /// Visits the entries of a kNamedTables key in file order: f(name, name_region, TableReader&).
  /// The caller reports a missing key: "required" means "at least one" here.
  template <typename F>
  void for_each_named(std::string_view key, const TableSpec& entry_spec, F&& f) const {
    const toml::table* named = read_table(key, false);
    if (named == nullptr) return;
    std::vector<std::pair<const toml::key*, const toml::node*>> entries;
    for (auto&& [name, node] : *named) entries.emplace_back(&name, &node);
    // toml++ keeps tables sorted by key; the file order is what gives joints their index.
    std::sort(entries.begin(), entries.end(), [](const auto& a, const auto& b) {
      const auto& pa = a.first->source().begin;
      const auto& pb = b.first->source().begin;
      return std::tie(pa.line, pa.column) < std::tie(pb.line, pb.column);
    });
    const Rule& rule = spec(key).rule;
    for (const auto& [name, node] : entries) {
      const std::string path = join_path(key_path(key), name->str());
      if (!rule.accepts(name->str())) {
        ctx_.diag.error(name->source(), path, "invalid name; expected " + std::string(rule.form));
      }
      if (const auto* t = node->as_table()) {
        const TableReader entry(ctx_, *t, path, entry_spec);
        f(std::string(name->str()), name->source(), entry);
      } else {
        ctx_.diag.error(node->source(), path, "expected a table, found " + found(*node));
      }
    }
  }

 private:
  void report_unknown_keys() const;

  Context& ctx_;
  const toml::table& table_;
  std::string path_;
  const TableSpec& spec_;
};

}  // namespace servoloop::daemon::detail
