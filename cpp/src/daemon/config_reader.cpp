#include "daemon/config_reader.hpp"

#include <cmath>

#include <sstream>

#include "servoloop/core/error.hpp"

namespace servoloop::daemon::detail {
namespace {

std::string render(const toml::node& node);

std::string render_array(const toml::array& array) {
  constexpr std::size_t kMaxShown = 4;
  const bool scalars = std::all_of(array.begin(), array.end(),
                                   [](const toml::node& n) { return !n.is_table() && !n.is_array(); });
  if (array.size() > kMaxShown || !scalars) return "of " + std::to_string(array.size()) + " elements";
  std::string out = "[";
  for (const toml::node& element : array) {
    if (out.size() > 1) out += ", ";
    out += render(element);
  }
  return out + "]";
}

template <typename T>
std::string streamed(const T& value) {
  std::ostringstream out;
  out << value;
  return out.str();
}

std::string render(const toml::node& node) {
  switch (node.type()) {
    case toml::node_type::string: return quote(node.as_string()->get());
    case toml::node_type::integer: return std::to_string(node.as_integer()->get());
    case toml::node_type::floating_point: return format_float(node.as_floating_point()->get());
    case toml::node_type::boolean: return node.as_boolean()->get() ? "true" : "false";
    case toml::node_type::date: return streamed(node.as_date()->get());
    case toml::node_type::time: return streamed(node.as_time()->get());
    case toml::node_type::date_time: return streamed(node.as_date_time()->get());
    case toml::node_type::array: return render_array(*node.as_array());
    case toml::node_type::table:
    case toml::node_type::none: break;
  }
  return {};
}

}  // namespace

void Diagnostics::throw_if_errors() const {
  if (errors_.empty()) return;
  const std::size_t n = errors_.size();
  std::string text = std::to_string(n) + (n == 1 ? " error in " : " errors in ") + source_;
  for (const std::string& line : in_file_order(errors_)) text += "\n" + line;
  throw ConfigError(text);
}

Diagnostics::Entry Diagnostics::entry(const Region& at, std::string_view path, std::string_view message) const {
  std::string text = source_;
  if (at.begin.line != 0) {
    text.append(":").append(std::to_string(at.begin.line));
    text.append(":").append(std::to_string(at.begin.column));
  }
  text.append(": ");
  // A key path reads whole up to a line's worth; a longer one (a key of thousands of
  // characters) is cut, as quoted values are.
  constexpr std::size_t kMaxPath = 160;
  if (path.size() > kMaxPath) text.append(path.substr(0, kMaxPath - 3)).append("...: ");
  else if (!path.empty()) text.append(path).append(": ");
  text.append(message);
  return {at.begin, std::move(text)};
}

std::vector<std::string> Diagnostics::in_file_order(std::vector<Entry> entries) {
  std::stable_sort(entries.begin(), entries.end(), [](const Entry& a, const Entry& b) {
    return std::tie(a.at.line, a.at.column) < std::tie(b.at.line, b.at.column);
  });
  std::vector<std::string> out;
  out.reserve(entries.size());
  for (Entry& e : entries) out.push_back(std::move(e.text));
  return out;
}

std::string found(const toml::node& node) {
  switch (node.type()) {
    case toml::node_type::string: return "string " + render(node);
    case toml::node_type::integer: return "integer " + render(node);
    case toml::node_type::floating_point: return "float " + render(node);
    case toml::node_type::boolean: return "boolean " + render(node);
    case toml::node_type::date: return "date " + render(node);
    case toml::node_type::time: return "time " + render(node);
    case toml::node_type::date_time: return "date-time " + render(node);
    case toml::node_type::array: return "array " + render(node);
    case toml::node_type::table: return "a table";
    case toml::node_type::none: break;
  }
  return "nothing";
}

std::optional<double> as_number(const toml::node& node) {
  if (const auto* i = node.as_integer()) return static_cast<double>(i->get());
  if (const auto* f = node.as_floating_point()) return f->get();
  return std::nullopt;
}

std::string did_you_mean(std::string_view word, std::span<const std::string_view> candidates) {
  const std::string_view guess = closest_match(word, candidates);
  return guess.empty() ? std::string() : "did you mean " + quote(guess) + "?";
}

std::string join_notes(std::initializer_list<std::string> parts) {
  std::string out;
  for (const std::string& part : parts) {
    if (part.empty()) continue;
    if (!out.empty()) out += out.back() == '?' ? " " : "; ";
    out += part;
  }
  return out;
}

std::filesystem::path Context::resolve(const std::string& text) const {
  const std::filesystem::path path(text);
  if (options.base_dir.empty() || path.is_absolute()) return path;
  return (options.base_dir / path).lexically_normal();
}

const toml::node* TableReader::find(std::string_view key, bool report_missing) const {
  const toml::node* node = table_.get(key);
  const KeySpec& k = spec(key);
  if (node == nullptr && k.required && report_missing) {
    ctx_.diag.error(where(), key_path(key), "required key missing; expected " + describe(k.rule));
  }
  return node;
}

void TableReader::reject(std::string_view key, const toml::node& node, std::string_view note) const {
  std::string message = "expected " + describe(spec(key).rule) + ", found " + found(node);
  if (!note.empty()) message += "; " + std::string(note);
  ctx_.diag.error(node.source(), key_path(key), message);
}

void TableReader::warn(std::string_view key, std::string_view message) const {
  const toml::node* node = table_.get(key);
  ctx_.diag.warning(node != nullptr ? node->source() : where(), key_path(key), message);
}

bool TableReader::read(std::string_view key, bool& out) const {
  const toml::node* node = find(key);
  if (node == nullptr) return false;
  if (const auto* b = node->as_boolean()) {
    out = b->get();
    return true;
  }
  reject(key, *node);
  return false;
}

bool TableReader::read(std::string_view key, double& out) const {
  const toml::node* node = find(key);
  if (node == nullptr) return false;
  const std::optional<double> value = as_number(*node);
  if (value && in_bounds(spec(key).rule, *value)) {
    out = *value;
    return true;
  }
  reject(key, *node);
  return false;
}

bool TableReader::read(std::string_view key, std::string& out) const {
  const toml::node* node = find(key);
  if (node == nullptr) return false;
  const auto* s = node->as_string();
  const Rule& rule = spec(key).rule;
  if (s != nullptr && (rule.accepts == nullptr || rule.accepts(s->get()))) {
    out = s->get();
    return true;
  }
  reject(key, *node);
  return false;
}

namespace {

std::string shape_text(Eigen::Index rows, Eigen::Index cols) {
  return std::to_string(rows) + " x " + std::to_string(cols);
}

// A TOML array of finite numbers, or nullopt.
std::optional<std::vector<double>> number_row(const toml::node& node) {
  const auto* array = node.as_array();
  if (array == nullptr) return std::nullopt;
  std::vector<double> out;
  for (const toml::node& e : *array) {
    const std::optional<double> v = as_number(e);
    if (!v || !std::isfinite(*v)) return std::nullopt;
    out.push_back(*v);
  }
  return out;
}

}  // namespace

bool TableReader::read_matrix(std::string_view key, Eigen::Index rows, Eigen::Index cols, Eigen::MatrixXd& out) const {
  const toml::node* node = find(key);
  if (node == nullptr) return false;
  const auto* array = node->as_array();
  const std::string wanted = "shape " + shape_text(rows, cols);
  if (array == nullptr || array->empty()) {
    reject(key, *node, wanted);
    return false;
  }
  if (spec(key).rule.kind == Kind::kMatrixOrList && !array->front().is_array()) {
    const auto diagonal = number_row(*node);
    if (!diagonal || rows != cols || static_cast<Eigen::Index>(diagonal->size()) != rows) {
      reject(key, *node, "a diagonal of " + std::to_string(rows) + " finite numbers, for " + wanted);
      return false;
    }
    out = Eigen::Map<const Eigen::VectorXd>(diagonal->data(), rows).asDiagonal();
    return true;
  }
  Eigen::MatrixXd m(rows, cols);
  bool ok = static_cast<Eigen::Index>(array->size()) == rows;
  for (Eigen::Index i = 0; ok && i < rows; ++i) {
    const auto row = number_row(*array->get(static_cast<std::size_t>(i)));
    ok = row && static_cast<Eigen::Index>(row->size()) == cols;
    for (Eigen::Index j = 0; ok && j < cols; ++j) m(i, j) = (*row)[static_cast<std::size_t>(j)];
  }
  if (!ok) {
    reject(key, *node, wanted + " (" + std::to_string(rows) + " rows of " + std::to_string(cols) + " finite numbers)");
    return false;
  }
  out = std::move(m);
  return true;
}

bool TableReader::read_poles(std::string_view key, std::size_t count, std::vector<std::complex<double>>& out) const {
  const toml::node* node = find(key);
  if (node == nullptr) return false;
  const auto* array = node->as_array();
  std::vector<std::complex<double>> poles;
  bool ok = array != nullptr && array->size() == count;
  for (std::size_t i = 0; ok && i < array->size(); ++i) {
    const toml::node& e = *array->get(i);
    if (const std::optional<double> v = as_number(e); v && std::isfinite(*v)) {
      poles.emplace_back(*v, 0.0);
    } else if (const auto pair = number_row(e); pair && pair->size() == 2) {
      poles.emplace_back((*pair)[0], (*pair)[1]);
    } else {
      ok = false;
    }
  }
  // Real gains need a conjugate-closed set: every complex pole's conjugate appears as often.
  for (std::size_t i = 0; ok && i < poles.size(); ++i) {
    const auto same = [&](std::complex<double> z) { return std::count(poles.begin(), poles.end(), z); };
    ok = poles[i].imag() == 0.0 || same(poles[i]) == same(std::conj(poles[i]));
  }
  if (!ok) {
    reject(key, *node, std::to_string(count) + " poles, complex ones as [re, im] in conjugate pairs");
    return false;
  }
  out = std::move(poles);
  return true;
}

bool TableReader::read_numbers(std::string_view key, std::size_t count, std::vector<double>& out) const {
  const toml::node* node = find(key);
  if (node == nullptr) return false;
  auto row = number_row(*node);
  const Rule& rule = spec(key).rule;
  if (!row || row->size() != count ||
      std::any_of(row->begin(), row->end(), [&](double v) { return !in_bounds(rule, v); })) {
    reject(key, *node, std::to_string(count) + " numbers");
    return false;
  }
  out = std::move(*row);
  return true;
}

bool TableReader::read_names(std::string_view key, std::vector<std::string>& out) const {
  const toml::node* node = find(key);
  if (node == nullptr) return false;
  const auto* array = node->as_array();
  const Rule& rule = spec(key).rule;
  std::vector<std::string> names;
  bool ok = array != nullptr && !array->empty();
  for (std::size_t i = 0; ok && i < array->size(); ++i) {
    const auto* s = array->get(i)->as_string();
    ok = s != nullptr && (rule.accepts == nullptr || rule.accepts(s->get())) &&
         std::find(names.begin(), names.end(), s->get()) == names.end();
    if (ok) names.push_back(s->get());
  }
  if (!ok) {
    reject(key, *node, "at least one name, each once");
    return false;
  }
  out = std::move(names);
  return true;
}

const toml::table* TableReader::read_table(std::string_view key, bool report_missing) const {
  const toml::node* node = find(key, report_missing);
  if (node == nullptr) return nullptr;
  if (const auto* t = node->as_table()) return t;
  reject(key, *node);
  return nullptr;
}

void TableReader::report_unknown_keys() const {
  std::vector<std::string_view> accepted;
  for (const KeySpec& k : spec_.keys) accepted.push_back(k.name);
  for (auto&& [key, node] : table_) {
    if (std::find(accepted.begin(), accepted.end(), key.str()) != accepted.end()) continue;
    ctx_.diag.error(key.source(), key_path(key.str()),
                    join_notes({"unknown key", did_you_mean(key.str(), accepted),
                               "accepted keys: " + join_list(accepted, false)}));
  }
}

}  // namespace servoloop::daemon::detail
