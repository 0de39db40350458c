#pragma once
// The configuration schema as data: every table, every key, what it accepts and what it means.
// The validator takes its key lists, rules and messages from here and docs/config.md is
// generated from here, so the file format, its error messages and its documentation cannot drift.
#include <cstdint>
#include <limits>
#include <span>
#include <string>
#include <string_view>

namespace servoloop::daemon::detail {

/// What kind of TOML value a key takes.
enum class Kind : std::uint8_t {
  kTable,          ///< a table of known keys
  kNamedTables,    ///< a table whose keys are user-chosen names, each a table (buses, joints)
  kBool,
  kInteger,        ///< TOML integer in [min, max]
  kNumber,         ///< TOML integer or float in the interval [min, max] (bounds may be open)
  kString,         ///< string accepted by `accepts`
  kChoice,         ///< one of `choices`
  kOctalMode,      ///< permission bits as an octal string ("0660")
  kNumberPair,     ///< [min, max], min < max
  kHoldOrNumber,   ///< "hold" or a number
  kMatrix,         ///< an array of rows, each an array of finite numbers (`form` gives the shape)
  kMatrixOrList,   ///< a matrix, or an array of finite numbers meaning its diagonal
  kPoles,          ///< an array of numbers or [re, im] pairs
  kNameList,       ///< an array of distinct strings accepted by `accepts`
  kNumberList,     ///< an array of finite numbers in [min, max] (`form` gives the length)
};

inline constexpr double kInf = std::numeric_limits<double>::infinity();

/// What a value must be; both checks and describes itself, so messages and docs agree.
struct Rule {
  Kind kind = Kind::kTable;
  double min = -kInf;
  double max = kInf;
  bool min_exclusive = false;
  bool max_exclusive = false;
  std::span<const std::string_view> choices{};
  std::string_view unit{};   ///< "[Hz]", appended to the description
  std::string_view form{};   ///< extra wording: what a string must look like, cross-key rules
  bool (*accepts)(std::string_view) = nullptr;  ///< kString: is this text acceptable?
};

/// One key of a table.
struct KeySpec {
  std::string_view name;
  Rule rule;
  bool required = false;
  std::string_view doc;
  std::string_view default_text{};  ///< docs default when the parsed default can't show it
};

/// One table of the document; `path` uses <name> for user-chosen keys.
struct TableSpec {
  std::string_view path;
  std::string_view doc;
  std::span<const KeySpec> keys;
};

/// The document's tables in reference order: the root first.
std::span<const TableSpec> schema_tables();

/// The table at `path` ("", "loop", "joints.<name>.controller"); std::logic_error if unknown.
const TableSpec& table_spec(std::string_view path);

/// The key `name` of `table`; std::logic_error if the schema has no such key (a programming bug).
const KeySpec& key_spec(const TableSpec& table, std::string_view name);

/// What the rule accepts, as messages and docs say it: "a number in 1 .. 20000 [Hz]".
std::string describe(const Rule& rule);

/// True when `value` satisfies the rule's bounds (NaN never does).
bool in_bounds(const Rule& rule, double value);

}  // namespace servoloop::daemon::detail
