#pragma once
// The configuration schema as data: every table, every key, what it accepts and what it means.
// Tables of a described struct (core/describe.hpp) take their keys from its describe(); the
// others are listed here. The validator takes its key lists, rules and messages from here and
// docs/config.md is generated from here, so the format, its messages and its docs cannot drift.
#include <span>
#include <string>
#include <string_view>

#include "servoloop/core/describe.hpp"

namespace servoloop::daemon::detail {

// The vocabulary is core's (core/describe.hpp): a key is a Param, what it accepts a ParamRule.
using Kind = ParamKind;
using Rule = ParamRule;
using KeySpec = Param;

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
