#pragma once
// One description per parameter set. A parameter struct lists its fields once, next to itself,
// in a free function found by argument-dependent lookup:
//
//   template <class V, class P> requires described_as<P, PidJointOptions>
//   constexpr void describe(V&& v, P& p) {
//     v(Param{"kp", number_at_least(0, "[N m/rad]"), "proportional gain", kRequired}, p.kp);
//     ...
//   }
//
// and every consumer is a visitor called once per field with its Param and a reference to the
// field: the daemon's TOML reader (with its file:line:col diagnostics), the JSON export, the key
// reference in docs/config.md and the Python attributes of the config classes. Adding a field is
// then one struct member and one describe() line; nothing copies parameters by hand.
#include <concepts>
#include <cstdint>
#include <limits>
#include <span>
#include <string_view>
#include <type_traits>
#include <vector>

namespace servoloop {

/// What kind of value a parameter (or a configuration key) takes.
enum class ParamKind : std::uint8_t {
  kTable,          ///< a table of known keys
  kNamedTables,    ///< a table whose keys are user-chosen names, each a table (buses, joints)
  kBool,
  kInteger,        ///< an integer in [min, max]
  kNumber,         ///< an integer or float in the interval [min, max] (bounds may be open)
  kString,         ///< a string accepted by `accepts`
  kChoice,         ///< one of `choices`; an enum field's value is its index in them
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
struct ParamRule {
  ParamKind kind = ParamKind::kTable;
  double min = -kInf;
  double max = kInf;
  bool min_exclusive = false;
  bool max_exclusive = false;
  std::span<const std::string_view> choices{};
  std::string_view unit{};   ///< "[Hz]", appended to the description
  std::string_view form{};   ///< extra wording: what a string must look like, cross-key rules
  bool (*accepts)(std::string_view) = nullptr;  ///< kString: is this text acceptable?
};

inline constexpr bool kRequired = true;

/// One described field: its key, what it accepts, its meaning.
struct Param {
  std::string_view name;            ///< the key ("kp"), also the Python attribute name
  ParamRule rule;
  std::string_view doc;             ///< meaning, one line
  bool required = false;            ///< the key must be given (there is no default)
  std::string_view default_text{};  ///< docs default when the field's value can't show it
};

/// True when P is T, const or not: the constraint of a describe(v, p) overload for T.
template <class P, class T>
concept described_as = std::same_as<std::remove_const_t<P>, T>;

/// True when describe(v, p) exists for a T.
template <class T>
concept Described = requires(T& p) { describe([](const Param&, auto&) {}, p); };

// --- rule builders: read like the reference table ------------------------------------------

constexpr ParamRule boolean() { return {.kind = ParamKind::kBool}; }
constexpr ParamRule integer_in(double lo, double hi, std::string_view form = {}) {
  return {.kind = ParamKind::kInteger, .min = lo, .max = hi, .form = form};
}
constexpr ParamRule number_in(double lo, double hi, std::string_view unit) {
  return {.kind = ParamKind::kNumber, .min = lo, .max = hi, .unit = unit};
}
constexpr ParamRule number_at_least(double lo, std::string_view unit) {
  return {.kind = ParamKind::kNumber, .min = lo, .max = kInf, .max_exclusive = true, .unit = unit};
}
constexpr ParamRule number_above(double lo, std::string_view unit) {
  return {.kind = ParamKind::kNumber, .min = lo, .max = kInf, .min_exclusive = true,
          .max_exclusive = true, .unit = unit};
}
constexpr ParamRule number_above_or_inf(double lo, std::string_view unit) {
  return {.kind = ParamKind::kNumber, .min = lo, .max = kInf, .min_exclusive = true, .unit = unit};
}
constexpr ParamRule finite_number() {
  return {.kind = ParamKind::kNumber, .min = -kInf, .max = kInf, .min_exclusive = true,
          .max_exclusive = true};
}
constexpr ParamRule string_of(bool (*accepts)(std::string_view), std::string_view form) {
  return {.kind = ParamKind::kString, .form = form, .accepts = accepts};
}
constexpr ParamRule choice(std::span<const std::string_view> names) {
  return {.kind = ParamKind::kChoice, .choices = names};
}

/// Every Param of T's description, in describe() order (set-up time: tables, docs).
template <Described T>
std::vector<Param> params_of() {
  std::vector<Param> out;
  T probe{};
  describe([&](const Param& p, auto&) { out.push_back(p); }, probe);
  return out;
}

}  // namespace servoloop
