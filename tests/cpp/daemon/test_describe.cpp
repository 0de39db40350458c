// One description per parameter set: a struct described once (core/describe.hpp) is read from
// TOML with the validator's diagnostics, written as JSON and listed in the key reference by the
// same visitors the daemon's real tables use, with no other edit. The Python side of the same
// claim is tests/python/test_config_attributes.py (attributes == schema keys for every table).
#include <gtest/gtest.h>

#include <array>
#include <string>
#include <toml++/toml.h>

#include "daemon/config_visitors.hpp"
#include "servoloop/core/error.hpp"

namespace servoloop::daemon {
namespace {

enum class Flavour : std::uint8_t { kPlain, kSpicy };
constexpr std::array<std::string_view, 2> kFlavourNames{"plain", "spicy"};

// A parameter struct of the kind a library area defines: fields plus one describe().
struct Probe {
  double gain = 2.5;
  std::uint32_t window = 4;
  bool enabled = true;
  Flavour flavour = Flavour::kPlain;
  double new_option_nm = 0.0;  // the field "added later": one member and one describe() line
};

template <class V, class P>
  requires described_as<P, Probe>
constexpr void describe(V&& v, P& p) {
  v(Param{"gain", number_at_least(0, "[N m/rad]"), "a gain", kRequired}, p.gain);
  v(Param{"window", integer_in(1, 10), "a window"}, p.window);
  v(Param{"enabled", boolean(), "a switch"}, p.enabled);
  v(Param{"flavour", choice(kFlavourNames), "a choice"}, p.flavour);
  v(Param{"new_option", number_in(-1, 1, "[N m]"), "the option added last"}, p.new_option_nm);
}

const std::vector<Param>& probe_keys() {
  static const std::vector<Param> keys = params_of<Probe>();
  return keys;
}

const detail::TableSpec kProbeTable{"probe", "A table of a described struct.", probe_keys()};

// Reads `text` as the probe table; returns the struct and the error text ("" when none).
std::pair<Probe, std::string> read_probe(const std::string& text) {
  const toml::table root = toml::parse(std::string_view(text), std::string_view("probe.toml"));
  detail::Diagnostics diag("probe.toml");
  const ParseOptions options;
  detail::Context ctx{diag, options, {}, {}, {}, {}, {}};
  const detail::TableReader r(ctx, root, "probe", kProbeTable);
  Probe p;
  detail::read_described(r, p);
  try {
    diag.throw_if_errors();
  } catch (const ConfigError& e) {
    return {p, e.what()};
  }
  return {p, ""};
}

TEST(Describe, ParamsComeInDescribeOrder) {
  std::vector<std::string_view> names;
  for (const Param& p : probe_keys()) names.push_back(p.name);
  EXPECT_EQ(names, (std::vector<std::string_view>{"gain", "window", "enabled", "flavour", "new_option"}));
}

TEST(Describe, TomlReaderReadsEveryFieldIncludingTheNewOne) {
  const auto [p, error] = read_probe("gain = 3\nwindow = 7\nenabled = false\nflavour = \"spicy\"\nnew_option = -0.5\n");
  EXPECT_EQ(error, "");
  EXPECT_EQ(p.gain, 3.0);
  EXPECT_EQ(p.window, 7u);
  EXPECT_FALSE(p.enabled);
  EXPECT_EQ(p.flavour, Flavour::kSpicy);
  EXPECT_EQ(p.new_option_nm, -0.5);
}

TEST(Describe, TomlReaderReportsWithPositionKeyPathAndSuggestion) {
  const auto [p, error] = read_probe("gain = 1\nnew_option = 2\nnew_optoin = 0\nflavour = \"spicey\"\n");
  EXPECT_NE(error.find("probe.toml:2:14: probe.new_option: expected a number in -1 .. 1 [N m], found integer 2"),
            std::string::npos)
      << error;
  EXPECT_NE(error.find("probe.toml:3:1: probe.new_optoin: unknown key; did you mean \"new_option\"?"),
            std::string::npos)
      << error;
  EXPECT_NE(error.find("probe.flavour: expected one of \"plain\", \"spicy\", found string \"spicey\"; did you mean "
                       "\"spicy\"?"),
            std::string::npos)
      << error;
  EXPECT_EQ(p.new_option_nm, 0.0);  // a rejected value leaves the default
  const auto missing = read_probe("window = 2\n").second;
  EXPECT_NE(missing.find("probe.gain: required key missing; expected a number >= 0 [N m/rad]"), std::string::npos)
      << missing;
}

TEST(Describe, JsonWriterWritesEveryFieldByKey) {
  Probe p;
  p.flavour = Flavour::kSpicy;
  p.new_option_nm = 0.25;
  nlohmann::ordered_json out = nlohmann::ordered_json::object();
  detail::write_described(p, out);
  EXPECT_EQ(out.dump(), R"({"gain":2.5,"window":4,"enabled":true,"flavour":"spicy","new_option":0.25})");
}

TEST(Describe, KeyReferenceListsEveryFieldWithItsDefault) {
  nlohmann::ordered_json defaults = {{"probe", nlohmann::ordered_json::object()}};
  detail::write_described(Probe{}, defaults["probe"]);
  const std::string table = detail::reference_table(kProbeTable, defaults);
  EXPECT_NE(table.find("| `probe.gain` | a number >= 0 [N m/rad] | required | a gain |"), std::string::npos) << table;
  EXPECT_NE(table.find("| `probe.flavour` | one of \"plain\", \"spicy\" | `\"plain\"` | a choice |"), std::string::npos)
      << table;
  EXPECT_NE(table.find("| `probe.new_option` | a number in -1 .. 1 [N m] | `0.0` | the option added last |"),
            std::string::npos)
      << table;
}

}  // namespace
}  // namespace servoloop::daemon
