// The key reference (docs/config.md) generated from the schema: accepted values from the rules,
// defaults from what the parser actually fills in for a minimal document.
#include <nlohmann/json.hpp>

#include "daemon/config_schema.hpp"
#include "daemon/config_text.hpp"
#include "servoloop/daemon/config.hpp"

namespace servoloop::daemon {
namespace {

using Json = nlohmann::ordered_json;

// Only the required keys, with the first protocol of the table: everything else in the parsed
// result is a default.
std::string minimal_config() {
  const drivers::ProtocolInfo& protocol = drivers::protocols().front();
  std::string text = "[buses.can0]\ninterface = \"vcan0\"\n[joints.j]\nbus = \"can0\"\n";
  text += "protocol = " + detail::quote(protocol.name) + "\nnode_id = " + std::to_string(protocol.node_id_min) + "\n";
  if (protocol.needs_model) text += "model = " + detail::quote(protocol.models().front()) + "\n";
  return text + "torque_limit = 1.0\n[joints.j.controller]\ntype = \"pid\"\nkp = 1.0\n";
}

// The value at a schema path ("joints.<name>.controller.kp") in the minimal document's JSON.
const Json* lookup(const Json& root, std::string_view path) {
  const Json* node = &root;
  std::string_view previous;
  while (!path.empty() && node != nullptr) {
    const std::size_t dot = path.find('.');
    std::string_view part = path.substr(0, dot);
    path = dot == std::string_view::npos ? std::string_view() : path.substr(dot + 1);
    if (part == "<name>") part = previous == "buses" ? "can0" : "j";
    const auto it = node->find(std::string(part));
    node = it != node->end() ? &*it : nullptr;
    previous = part;
  }
  return node;
}

// A JSON default as TOML would write it ("" for tables: their keys have their own rows).
std::string toml_text(const Json& value) {
  if (value.is_string()) return detail::quote(value.get<std::string>());
  if (value.is_number_float()) return detail::format_float(value.get<double>());
  if (value.is_array()) {
    std::string out = "[";
    for (const Json& element : value) out += (out.size() > 1 ? ", " : "") + toml_text(element);
    return out + "]";
  }
  if (value.is_object()) return {};
  return value.dump();
}

std::string default_of(const detail::KeySpec& key, const Json& defaults, const std::string& path) {
  if (key.required) return "required";
  if (!key.default_text.empty()) return std::string(key.default_text);
  const Json* value = lookup(defaults, path);
  if (value == nullptr) return {};
  // to_json writes an unbounded number as null (JSON has no infinity); TOML spells it inf.
  if (value->is_null() && key.rule.kind == detail::Kind::kNumber) return "inf";
  return toml_text(*value);
}

// Table cells: a pipe would end the cell, and a bare <name> would be read as an HTML tag.
std::string cell(std::string_view text) {
  std::string out;
  for (const char c : text) {
    if (c == '|') out += "\\|";
    else if (c == '<') out += "&lt;";
    else out += c;
  }
  return out;
}

std::string code(std::string_view text) {
  if (text.empty()) return {};
  std::string out = "`";
  return out.append(text).append("`");
}

}  // namespace

namespace detail {

std::vector<ConfigKeyInfo> table_keys(const TableSpec& table, const Json& defaults) {
  std::vector<ConfigKeyInfo> out;
  for (const KeySpec& key : table.keys) {
    std::string path = table.path.empty() ? std::string(key.name) : std::string(table.path) + "." + std::string(key.name);
    std::string default_value = default_of(key, defaults, path);
    out.push_back({std::move(path), describe(key.rule), std::move(default_value), std::string(key.doc)});
  }
  return out;
}

std::string reference_table(const TableSpec& table, const Json& defaults) {
  const std::vector<ConfigKeyInfo> keys = table_keys(table, defaults);
  std::string out = table.path.empty() ? "### Top level\n\n" : "### `[" + std::string(table.path) + "]`\n\n";
  out += cell(table.doc) + "\n\n| key | accepted | default | meaning |\n|---|---|---|---|\n";
  for (std::size_t i = 0; i < table.keys.size(); ++i) {
    const ConfigKeyInfo& k = keys[i];
    const bool literal = !table.keys[i].required && table.keys[i].default_text.empty();
    out += "| " + code(k.path) + " | " + cell(k.accepted) + " | " +
           (literal ? code(k.default_value) : cell(k.default_value)) + " | " + cell(k.doc) + " |\n";
  }
  return out + "\n";
}

}  // namespace detail

namespace {

Json minimal_defaults() { return Json::parse(to_json(parse_config(minimal_config(), "<defaults>"))); }

}  // namespace

std::vector<ConfigKeyInfo> config_schema() {
  const Json defaults = minimal_defaults();
  std::vector<ConfigKeyInfo> out;
  for (const detail::TableSpec& table : detail::schema_tables()) {
    std::vector<ConfigKeyInfo> keys = detail::table_keys(table, defaults);
    out.insert(out.end(), std::make_move_iterator(keys.begin()), std::make_move_iterator(keys.end()));
  }
  return out;
}

std::string config_reference_markdown() {
  const Json defaults = minimal_defaults();
  std::string out;
  for (const detail::TableSpec& table : detail::schema_tables()) out += detail::reference_table(table, defaults);
  return out;
}

}  // namespace servoloop::daemon
