// The daemon's two parsers of outside input fuzzed from the tests' own inputs: the control
// socket's request handler (ControlServer::handle_request, on a lockstep daemon whose loop runs
// between batches) and the config loader (parse_config). The seeds are the raw string literals
// of test_control_server.cpp and test_config.cpp, the repository's config files and a few
// extremes; each input is one to four mutations of a seed: byte edits (flips, insertions,
// deletions, repeats, splices of two seeds) and edits that know the format (JSON: values swapped
// for huge, NaN-like, negative, deeply nested or long ones, keys given twice; TOML: the same for
// values, plus tables and keys given twice, unterminated strings, many joints). ASan and UBSan
// run this binary (tools/run-tests.sh; the long campaign is tools/fuzz-daemon-inputs.sh,
// docs/fuzzing.md). SERVOLOOP_FUZZ_INPUTS (inputs per parser) and SERVOLOOP_FUZZ_SEED set the
// run; the same pair reruns the same inputs, and a failing input is printed escaped with its index.
#include <gtest/gtest.h>

#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
#include <sanitizer/common_interface_defs.h>
#endif

#include <fcntl.h>
#include <unistd.h>

#include <cctype>
#include <charconv>
#include <csignal>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>
#include <random>
#include <set>
#include <sstream>
#include <string>
#include <string_view>
#include <typeinfo>
#include <utility>
#include <vector>

#include "servoloop/core/error.hpp"
#include "servoloop/core/joint.hpp"
#include "servoloop/daemon/config.hpp"
#include "servoloop/daemon/control_server.hpp"
#include "served_daemon.hpp"
#include "sim_rig.hpp"

namespace {

using namespace servoloop;
using nlohmann::json;
namespace fs = std::filesystem;

constexpr std::uint64_t kDefaultSeed = 20261307;
constexpr std::uint64_t kDefaultInputs = 20'000;  // per parser: a few seconds under ASan
// What the socket hands the handler at most (a longer line closes the client, ServerParams).
const std::size_t kMaxRequestBytes = daemon::ServerParams{}.max_request_bytes;
constexpr std::size_t kMaxConfigBytes = 256 * 1024;
constexpr std::size_t kRequestsPerBatch = 32;  // then the loop runs kCyclesPerBatch cycles
constexpr int kCyclesPerBatch = 2;

const fs::path kTests = fs::path(SERVOLOOP_TEST_DATA).parent_path() / "cpp" / "daemon";
const fs::path kRepo = fs::path(SERVOLOOP_TEST_DATA).parent_path().parent_path();

std::uint64_t env_number(const char* name, std::uint64_t fallback) {
  const char* text = std::getenv(name);
  if (text == nullptr || *text == '\0') return fallback;
  std::uint64_t value = 0;
  const std::string_view s(text);
  const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), value);
  if (ec != std::errc() || end != s.data() + s.size()) {
    ADD_FAILURE() << name << " must be a non-negative integer, got '" << s << "'";
    return fallback;
  }
  return value;
}

// Printable ASCII as is, the rest as 3-digit octal escapes (unambiguous in a C++ literal).
std::string escaped(std::string_view s) {
  constexpr std::size_t kShown = 4096;
  std::string out = "\"";
  for (std::size_t i = 0; i < s.size() && i < kShown; ++i) {
    const auto c = static_cast<unsigned char>(s[i]);
    if (c == '"' || c == '\\') {
      out += '\\';
      out += static_cast<char>(c);
    } else if (c >= 0x20 && c < 0x7f) {
      out += static_cast<char>(c);
    } else {
      char code[8];
      std::snprintf(code, sizeof(code), "\\%03o", c);
      out += code;
    }
  }
  out += '"';
  if (s.size() > kShown) out += " ... (" + std::to_string(s.size()) + " bytes in all)";
  return out;
}

// The input in flight, written to fuzz-crash-<parser>.bin in the working directory (with a line
// on stderr naming it) if the process dies on it: a sanitizer's report, an assert, a terminate.
struct InFlight {
  const char* parser = "";
  std::uint64_t index = 0;
  const std::string* input = nullptr;
};
InFlight g_in_flight;

// Async-signal-safe: only write(2), open(2) and close(2).
void dump_in_flight() {
  if (g_in_flight.input == nullptr) return;
  char digits[24] = {};
  std::size_t n = sizeof(digits) - 1;  // the last one is the terminating NUL
  for (std::uint64_t v = g_in_flight.index; n == sizeof(digits) - 1 || v > 0; v /= 10) {
    digits[--n] = static_cast<char>('0' + v % 10);
  }
  char path[64] = "fuzz-crash-";
  std::size_t len = std::strlen(path);
  for (const char* p = g_in_flight.parser; *p != '\0' && len < sizeof(path) - 5; ++p) path[len++] = *p;
  std::memcpy(path + len, ".bin", 5);
  auto say = [](const char* text) { [[maybe_unused]] auto w = ::write(2, text, std::strlen(text)); };
  say("\n[fuzz] died on input #");
  say(digits + n);
  say(", written to ");
  say(path);
  say("\n");
  const int fd = ::open(path, O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) return;
  [[maybe_unused]] auto w = ::write(fd, g_in_flight.input->data(), g_in_flight.input->size());
  ::close(fd);
}

void on_abort(int sig) {
  dump_in_flight();
  ::signal(sig, SIG_DFL);
  ::raise(sig);
}

// An abort (assert, std::terminate) or a sanitizer's report dumps the input in flight first.
void report_deaths() {
  ::signal(SIGABRT, &on_abort);
#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
  __sanitizer_set_death_callback(&dump_in_flight);
#endif
}

std::string read_text(const fs::path& path) {
  std::ifstream in(path);
  std::ostringstream out;
  out << in.rdbuf();
  return out.str();
}

// The raw string literals R"(...)" of a test source: the inputs its tests send and expect.
std::vector<std::string> raw_strings(const fs::path& source) {
  const std::string text = read_text(source);
  std::vector<std::string> out;
  for (std::size_t at = text.find("R\"("); at != std::string::npos; at = text.find("R\"(", at)) {
    const std::size_t begin = at + 3;
    const std::size_t end = text.find(")\"", begin);
    if (end == std::string::npos) break;
    out.push_back(text.substr(begin, end - begin));
    at = end + 2;
  }
  return out;
}


std::string repeated(std::string_view unit, std::size_t n) {
  std::string out;
  out.reserve(unit.size() * n);
  for (std::size_t i = 0; i < n; ++i) out += unit;
  return out;
}

/// Seeded choices and the byte-level edits every input gets; the format's own edits are below.
class Mutator {
 public:
  Mutator(std::uint64_t seed, std::vector<std::string> corpus, std::vector<std::string> tokens)
      : rng_(seed), corpus_(std::move(corpus)), tokens_(std::move(tokens)) {}

  std::uint64_t pick(std::uint64_t n) { return n == 0 ? 0 : rng_() % n; }
  template <class T, std::size_t N>
  const T& one_of(const T (&items)[N]) {
    return items[pick(N)];
  }
  const std::string& one_of(const std::vector<std::string>& items) { return items[pick(items.size())]; }
  const std::string& seed_input() { return one_of(corpus_); }
  /// Mostly small, sometimes up to `max`: 1 << (0..log2(max)), plus a random remainder.
  std::size_t size_up_to(std::size_t max) {
    std::size_t bits = 0;
    while ((std::size_t{2} << bits) <= max) ++bits;
    const std::size_t base = std::size_t{1} << pick(bits + 1);
    return std::min(max, base + pick(base));
  }
  double any_double() {
    switch (pick(3)) {
      case 0: return std::uniform_real_distribution<double>(-40.0, 40.0)(rng_);
      case 1: return std::pow(10.0, std::uniform_real_distribution<double>(-320.0, 308.0)(rng_)) * (pick(2) ? 1 : -1);
      default: return static_cast<double>(static_cast<std::int64_t>(rng_()));
    }
  }
  std::size_t position(const std::string& s) { return pick(s.size() + 1); }

  /// One byte-level edit of s.
  void edit_bytes(std::string& s) {
    static constexpr unsigned char kBytes[] = {0x00, 0x7f, 0x80, 0xff, 0xc3, 0xe2, 0xf0, '"', '\\', '{', '}', '[',
                                               ']',  ',',  ':',  '\n', ' ',  '0',  '-',  'e', '.',  '=', '\'', '#'};
    switch (pick(9)) {
      case 0:  // flip a bit
        if (!s.empty()) s[pick(s.size())] ^= static_cast<char>(1u << pick(8));
        break;
      case 1:  // a byte made a delimiter, a UTF-8 lead or an extreme
        if (!s.empty()) s[pick(s.size())] = static_cast<char>(one_of(kBytes));
        break;
      case 2:  // a token of the format
        s.insert(position(s), one_of(tokens_));
        break;
      case 3:  // random bytes
        for (std::uint64_t k = 0, n = 1 + pick(8); k < n; ++k) s.insert(position(s), 1, static_cast<char>(rng_()));
        break;
      case 4: {  // a range deleted
        const std::size_t at = position(s);
        s.erase(at, 1 + pick(std::max<std::size_t>(16, s.size() / 2)));
        break;
      }
      case 5: {  // a range repeated (lengths, nesting)
        const std::size_t at = position(s), n = 1 + pick(16);
        const std::string range = s.substr(at, n);
        s.insert(at, repeated(range, size_up_to(1024)));
        break;
      }
      case 6: {  // spliced with another seed
        const std::string& other = seed_input();
        s = s.substr(0, position(s)) + other.substr(pick(other.size() + 1));
        break;
      }
      case 7:  // truncated
        s.resize(position(s));
        break;
      default: {  // a range copied elsewhere
        const std::string range = s.substr(position(s), 1 + pick(32));
        s.insert(position(s), range);
      }
    }
  }

 private:
  std::mt19937_64 rng_;
  std::vector<std::string> corpus_;
  std::vector<std::string> tokens_;
};

// --- control socket requests ------------------------------------------------------------------

// Lines the tests do not send in raw strings, and the extremes the handler must also refuse.
const std::vector<std::string> kExtraRequests = {
    R"({"cmd":"status")",
    "{'cmd':'status'}",
    R"({"cmd":"status"}})",
    "",
    "{",
    "status",
    R"({ "cmd" : "stop" })",
    R"({"cmd":"st\u006fp"})",
    R"({"cmd":"stop","cmd":"stop"})",
    R"({"cmd":"set","joint":"sh\u006fulder","position":0.25})",
    R"({"cmd":"set","joint":"\u00e9\ud83d\ude00","position":0.1})",
    "{\"cmd\":\"set\",\"joint\":\"\xc3\xa9\xf0\x9f\x98\x80\",\"position\":0.1}",
    "{\"cmd\":\"set\",\"joint\":\"\xff\",\"position\":0.1}",
    "{\"cmd\":\"set\",\"joint\":\"elbow\",\"position\":\"x" + repeated("\xc3\xa9", 20) + "\"}",
    R"({"cmd":"set","joint":"elbow","position":2.999999999999999,"velocity":-20,"torque_ff":3})",
    R"({"cmd":"set","joint":"cia5","position":-3,"velocity":20.0,"torque_ff":-3.0})",
    R"({"cmd":"set","joint":"elbow","position":-0.0,"velocity":5e-324,"torque_ff":-1e-320})",
    R"({"cmd":"set","joint":"elbow","position":{"a":[1,{"b":[2,3]}]}})",
    R"({"cmd":"set","joint":"elbow","position":[[[[[[[[[[0.1]]]]]]]]]]})",
    R"({"cmd":"reset","note":{"deep":[[[[1]]]]}})",
};

const std::vector<std::string> kJsonTokens = {
    "{", "}", "[", "]", ",", ":", "\"", "\\", "\\u", "\\ud83d", "null", "true", "false", "\"cmd\"", "\"stop\"",
    "\"set\"", "\"reset\"", "\"status\"", "\"joint\"", "\"position\"", "\"velocity\"", "\"torque_ff\"", "1e308",
    "-", "0x10", "NaN", "\xc3\xa9", "\xf0\x9f\x98\x80", "\t", "\r", " "};

const std::vector<std::string> kRequestKeys = {"cmd",         "joint", "position", "velocity", "torque_ff",
                                               "acceleration", "",      "Cmd",      "cmd\u0001", "\xc3\xa9"};

// A value as raw JSON text (or text that is almost JSON: NaN, 1e999).
std::string json_value(Mutator& m) {
  static const std::string kFixed[] = {
      "0", "-0", "-0.0", "3", "-3", "3.0000000000000004", "-3.0000000000000004", "2.9999999", "20", "-20",
      "20.000000000000004", "3.01", "1e308", "-1e308", "1.7976931348623157e308", "5e-324", "1e-400", "1e309",
      "-1e309", "1e999", "18446744073709551615", "18446744073709551616", "-9223372036854775808",
      "-9223372036854775809", "123456789012345678901234567890", "NaN", "nan", "-NaN", "Infinity", "-Infinity", "inf",
      "0x1p3", "01", "1.", ".5", "+1", "\"NaN\"", "\"1e999\"", "\"0.1\"", "null", "true", "false", "[]", "{}",
      "[0.1]", "{\"a\":1}", "{\"a\":1,\"a\":2}", "\"\"", "\"shoulder\"", "\"elbow\"", "\"cia5\"", "\"Shoulder\"",
      "\"shoulder \"", "\"shoulder\\u0000\"", "\"status\"", "\"set\"", "\"reset\"", "\"stop\"", "\"STOP\"",
      "\"st\\u006fp\"", "\"\\u00e9\"", "\"\\ud83d\\ude00\"", "\"\\ud800\"", "\"\\udc00\\ud800\"", "\"\xff\xfe\"",
      "\"\xc3\"", "\"\xed\xa0\x80\"", "\"\xc0\xaf\"", "\"\xf4\x90\x80\x80\""};
  static const std::string kUnits[] = {"a", "\xc3\xa9", "\xf0\x9f\x98\x80", "\\n", "\\u0000", "\\\"", "\\ud83d\\ude00", "\\\\"};
  switch (m.pick(5)) {
    case 0:
    case 1: return m.one_of(kFixed);
    case 2: return json(m.any_double()).dump();
    case 3: {  // a long string, its multi-byte characters at any offset
      const std::string& unit = m.one_of(kUnits);
      return "\"" + repeated("a", m.pick(4)) + repeated(unit, m.size_up_to(kMaxRequestBytes / unit.size())) + "\"";
    }
    default: {  // deep nesting, up to what fits in a request
      const std::size_t depth = m.size_up_to(kMaxRequestBytes / 2);
      return m.pick(2) ? repeated("[", depth) + repeated("]", depth)
                       : repeated("{\"a\":", depth / 3) + "1" + repeated("}", depth / 3);
    }
  }
}

// How deep arrays and objects nest in s (outside strings).
std::size_t nesting(const std::string& s) {
  std::size_t depth = 0, deepest = 0;
  bool in_string = false;
  for (std::size_t i = 0; i < s.size(); ++i) {
    const char c = s[i];
    if (in_string) {
      if (c == '\\') ++i;
      else in_string = c != '"';
    } else if (c == '"') {
      in_string = true;
    } else if (c == '[' || c == '{') {
      deepest = std::max(deepest, ++depth);
    } else if ((c == ']' || c == '}') && depth > 0) {
      --depth;
    }
  }
  return deepest;
}

// One edit that knows JSON, of an input that is a JSON object (others get a byte edit). Only
// shallow ones are edited: json::dump recurses, and the edit must not be what overflows the stack.
void edit_json(Mutator& m, std::string& s) {
  if (nesting(s) > 64) return m.edit_bytes(s);
  json request = json::parse(s, nullptr, false);
  if (request.is_discarded() || !request.is_object()) return m.edit_bytes(s);
  auto some_key = [&]() -> std::string {
    if (request.empty() || m.pick(2) == 0) return m.one_of(kRequestKeys);
    auto it = request.begin();
    std::advance(it, static_cast<std::ptrdiff_t>(m.pick(request.size())));
    return it.key();
  };
  switch (m.pick(5)) {
    case 0:
    case 1: {  // a value swapped for another, as raw text
      const std::string placeholder = "\x01value\x01";
      request[some_key()] = placeholder;
      s = request.dump();
      s.replace(s.find("\"\\u0001value\\u0001\""), 19, json_value(m));
      return;
    }
    case 2:  // a key given twice
      s.insert(s.find('{') + 1, json(some_key()).dump() + ":" + json_value(m) + ",");
      return;
    case 3:  // a key left out
      request.erase(some_key());
      s = request.dump();
      return;
    default:  // the whole request nested in another
      s = m.pick(2) ? "[" + s + "]" : R"({"cmd":"set","joint":"elbow","position":)" + s + "}";
  }
}

std::string next_request(Mutator& m) {
  std::string s = m.seed_input();
  if (m.pick(16) == 0) return s;  // the seeds themselves (a valid stop among them)
  for (std::uint64_t k = 0, edits = 1 + m.pick(4); k < edits; ++k) m.pick(2) ? edit_json(m, s) : m.edit_bytes(s);
  if (s.size() > kMaxRequestBytes) s.resize(kMaxRequestBytes);
  return s;
}

// Empty, or why the reply is not one JSON object line with "ok" (and "error" when false).
std::string bad_reply(const std::string& reply) {
  if (reply.find('\n') != std::string::npos) return "the reply is not a single line";
  const json r = json::parse(reply, nullptr, false);
  if (r.is_discarded()) return "the reply is not valid JSON";
  if (!r.is_object()) return "the reply is not an object";
  const auto ok = r.find("ok");
  if (ok == r.end() || !ok->is_boolean()) return "the reply has no boolean \"ok\"";
  if (*ok == false) {
    const auto error = r.find("error");
    if (error == r.end() || !error->is_string() || error->get_ref<const std::string&>().empty()) {
      return "a refusal without an \"error\" message";
    }
  }
  return {};
}

// True when the line is exactly a valid stop: an object whose one key, given once, is "cmd": "stop".
bool is_stop(const std::string& line) {
  int keys = 0;
  const json::parser_callback_t count = [&](int, json::parse_event_t event, json&) {
    keys += event == json::parse_event_t::key;
    return true;
  };
  const json r = json::parse(line, count, /*allow_exceptions=*/false);
  return !r.is_discarded() && r.is_object() && keys == 1 && r.size() == 1 && r.contains("cmd") && r["cmd"] == "stop";
}

// The "cmd" of a request that parses, else empty.
std::string command(const std::string& line) {
  const json r = json::parse(line, nullptr, false);
  return r.is_object() && r.contains("cmd") && r["cmd"].is_string() ? r["cmd"].get<std::string>() : "";
}

bool same(const Setpoint& a, const Setpoint& b) {
  return a.position_rad == b.position_rad && a.velocity_rad_s == b.velocity_rad_s &&
         a.acceleration_rad_s2 == b.acceleration_rad_s2 && a.torque_ff_nm == b.torque_ff_nm;
}

std::string held(const Setpoint& s) {
  std::ostringstream o;
  o << "{" << s.position_rad << ", " << s.velocity_rad_s << ", " << s.acceleration_rad_s2 << ", " << s.torque_ff_nm << "}";
  return o.str();
}

// Empty, or why the setpoints the loop holds after a request are not what it may hold: every one
// finite and within its joint's limits, changed only by an accepted set and then to its values.
std::string bad_setpoints(const daemon::Config& cfg, const rt::SetpointTable& before, const rt::SetpointTable& after,
                          const std::string& line, bool accepted_set) {
  std::size_t set_joint = cfg.joints.size();
  Setpoint wanted;
  if (accepted_set) {
    const json r = json::parse(line);  // the handler accepted it
    for (std::size_t i = 0; i < cfg.joints.size(); ++i) {
      if (cfg.joints[i].name == r.at("joint").get<std::string>()) set_joint = i;
    }
    if (set_joint == cfg.joints.size()) return "a set of an unknown joint was accepted";
    wanted = {r.at("position").get<double>(), r.value("velocity", 0.0), 0.0, r.value("torque_ff", 0.0)};
  }
  for (std::size_t i = 0; i < cfg.joints.size(); ++i) {
    const daemon::JointConfig& j = cfg.joints[i];
    const Setpoint& s = after.joints[i];
    const std::string who = "joint " + j.name + " holds " + held(s);
    if (!std::isfinite(s.position_rad) || !std::isfinite(s.velocity_rad_s) || !std::isfinite(s.torque_ff_nm)) {
      return who + ": not finite";
    }
    if (s.position_rad < j.position_min_rad || s.position_rad > j.position_max_rad ||
        std::fabs(s.velocity_rad_s) > j.velocity_limit_rad_s || std::fabs(s.torque_ff_nm) > j.torque_limit_nm) {
      return who + ": outside its limits";
    }
    if (i == set_joint ? !same(s, wanted) : !same(s, before.joints[i])) {
      return who + (i == set_joint ? ", not the set's " + held(wanted) : ", changed from " + held(before.joints[i]));
    }
  }
  return {};
}

// Empty, or why the loop's last cycle commanded something no setpoint may make it command.
std::string bad_commands(const daemon::Config& cfg, const rt::LoopStatus& s) {
  for (std::size_t i = 0; i < cfg.joints.size(); ++i) {
    const double c = s.last.joints[i].command_nm;
    if (!std::isfinite(c) || std::fabs(c) > cfg.joints[i].torque_limit_nm) {
      return "joint " + cfg.joints[i].name + " commanded " + std::to_string(c) + " N m in cycle " +
             std::to_string(s.last.cycle);
    }
  }
  return {};
}

/// The first failure of a run and how many there were.
struct Failures {
  std::uint64_t count = 0;
  std::string first;

  void add(const char* parser, std::uint64_t seed, std::uint64_t index, const std::string& input, const std::string& why) {
    if (count++ == 0) {
      first = std::string(parser) + " input #" + std::to_string(index) + " of seed " + std::to_string(seed) + ": " +
              why + "\n  input: " + escaped(input);
    }
  }
};

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

void print_figures(const char* what, std::uint64_t n, std::uint64_t seed, double s, std::uint64_t accepted,
                   std::uint64_t refused, const std::string& more) {
  std::cout << "[fuzz] " << what << ": " << n << " inputs (seed " << seed << ") in " << s << " s, "
            << static_cast<double>(n) / s << " inputs/s: " << accepted << " accepted, " << refused << " refused"
            << more << "\n";
}

/// The request handler of a served lockstep daemon, one fuzzed line at a time.
class RequestFuzz {
 public:
  explicit RequestFuzz(std::uint64_t seed) : seed_(seed) { restart(); }

  void run(std::uint64_t index, const std::string& line) {
    const daemon::Config& cfg = daemon_->d.runtime.config();
    const rt::SetpointTable before = daemon_->d.runtime.loop().setpoints().load();
    std::string reply, why;
    try {  // serve() lets an exception out, and servoloopd would end on it
      reply = daemon_->server.handle_request(line);
      why = bad_reply(reply);
    } catch (const std::exception& e) {
      why = std::string("handle_request threw ") + typeid(e).name() + ": " + e.what();
    }
    const rt::SetpointTable after = daemon_->d.runtime.loop().setpoints().load();
    const json r = why.empty() ? json::parse(reply) : json();
    const bool ok = why.empty() && r.at("ok") == true;
    ok ? ++accepted : ++refused;
    const bool stop = is_stop(line);
    if (why.empty()) why = bad_setpoints(cfg, before, after, line, ok && command(line) == "set");
    if (why.empty() && daemon_->server.stop_requested() != stop) {
      why = stop ? "a valid stop did not set stop_requested()" : "stop_requested() set by a request that is no valid stop";
    }
    if (why.empty() && stop && r != json{{"ok", true}}) why = "a valid stop was answered " + reply;
    if (!why.empty()) failures.add("request", seed_, index, line, why + "\n  reply: " + escaped(reply));
    if (stop || daemon_->server.stop_requested()) {  // a stopped daemon answers nothing more of interest
      ++stops;
      restart();
    } else if (++in_batch_ == kRequestsPerBatch) {
      in_batch_ = 0;
      daemon_->d.tick(kCyclesPerBatch);  // the supervisor and controllers see the setpoints
      if (const std::string bad = bad_commands(cfg, daemon_->d.status()); !bad.empty()) {
        failures.add("request", seed_, index, line, "after this batch " + bad);
      }
      faulted_batches += daemon_->d.status().fault.reason != rt::FaultReason::kNone;
    }
  }

  std::uint64_t accepted = 0, refused = 0, stops = 0, daemons = 0, faulted_batches = 0;
  Failures failures;

 private:
  void restart() {
    daemon_.reset();  // its socket path goes before the next one is bound
    daemon_ = std::make_unique<test::ServedDaemon>();
    test::ServedDaemon& s = *daemon_;
    s.server.on_wait_round([&s] { s.d.tick(); });  // a reset waits on lockstep cycles
    ++daemons;
    in_batch_ = 0;
  }

  std::uint64_t seed_;
  std::unique_ptr<test::ServedDaemon> daemon_;
  std::size_t in_batch_ = 0;
};

TEST(FuzzInputs, ControlRequestsGetOneJsonLineEachAndOnlyValidSetsAndStopsActOnTheLoop) {
  report_deaths();
  const std::uint64_t seed = env_number("SERVOLOOP_FUZZ_SEED", kDefaultSeed);
  const std::uint64_t n = env_number("SERVOLOOP_FUZZ_INPUTS", kDefaultInputs);
  std::vector<std::string> corpus = raw_strings(kTests / "test_control_server.cpp");
  ASSERT_GT(corpus.size(), 30u) << "the seeds are the request lines of test_control_server.cpp";
  corpus.insert(corpus.end(), kExtraRequests.begin(), kExtraRequests.end());
  Mutator m(seed, corpus, kJsonTokens);
  RequestFuzz fuzz(seed);
  const auto t0 = std::chrono::steady_clock::now();
  std::string line;
  g_in_flight = {"request", 0, &line};
  for (std::uint64_t i = 0; i < n; ++i) {
    line = next_request(m);
    g_in_flight.index = i;
    fuzz.run(i, line);
  }
  g_in_flight.input = nullptr;
  print_figures("control requests", n, seed, seconds_since(t0), fuzz.accepted, fuzz.refused,
                "; " + std::to_string(corpus.size()) + " seeds, " + std::to_string(fuzz.stops) + " stops (" +
                    std::to_string(fuzz.daemons) + " daemons), " + std::to_string(fuzz.faulted_batches) +
                    " batches ended faulted");
  EXPECT_EQ(fuzz.failures.count, 0u) << fuzz.failures.first;
  EXPECT_GT(fuzz.accepted, n / 100) << "the run must reach the accepting paths";
}

// --- config files -----------------------------------------------------------------------------

const std::vector<std::string> kTomlTokens = {
    "[", "]", "[[", "]]", "=", "\"", "'", "'''", "\"\"\"", "\\", "\\u", "\\U", "\n", "#", ".", ",", "{", "}",
    "inf", "nan", "-", "+", "_", "0x", "1e", "true", "false", "[joints.x]", "[buses.can0]", "[loop]", "\xc3\xa9",
    "\xf0\x9f\x98\x80", "\r\n", "\t"};

// A value as raw TOML text (or text that is almost TOML).
std::string toml_value(Mutator& m, const std::vector<std::string>& lines) {
  static const std::string kFixed[] = {
      "inf", "-inf", "+inf", "nan", "-nan", "+nan", "1e308", "1.7976931348623157e308", "1e309", "-1e309", "1e-400",
      "5e-324", "9223372036854775807", "9223372036854775808", "-9223372036854775808", "-9223372036854775809",
      "0x7FFFFFFFFFFFFFFF", "0xFFFFFFFFFFFFFFFF", "0o777", "0b101", "1_000", "4294967295", "4294967296",
      "2147483648", "65536", "256", "128", "127", "100000", "20001", "20000", "1", "0", "-0", "-1", "-0.0", "1e-9",
      "3.0", "-3.0", "01", "1.", ".5", "true", "false", "\"\"", "\"\xc3\xa9\xf0\x9f\x98\x80\"", "\"\\u00e9\"",
      "\"\\U0001F600\"", "\"\\uD800\"", "\"\\x41\"", "'\xff'", "\"\xc0\xaf\"", "'lit'", "\"unterminated", "'unterminated",
      "'''multi", "\"\"\"multi", "\"\"\"a\"\"\"", "[]", "[1, 2]", "[2, 1]", "[1, \"a\"]", "[[1, 2], [3, 4]]",
      "[1.0, inf]", "[nan, 1]", "[-3.0, 3.0, 4.0]", "{}", "{ a = 1 }", "{ type = \"pid\", kp = 1 }",
      "1979-05-27T07:32:00Z", "07:32:00", "1979-05-27", "\"mit\"", "\"cia402\"", "\"odrive\"", "\"pid\"",
      "\"lqr\"", "\"place\"", "\"state_feedback\"", "\"computed_torque\"", "\"gravity_pd\"", "\"drive_position\"",
      "\"drive_velocity\"", "\"inverse_dynamics\"", "\"alpha_beta\"",
      "\"kalman\"", "\"damp\"", "\"hold\"", "\"quick_stop\"", "\"zero_torque\"", "\"disable\"", "\"can0\"",
      "\"vcan0\"", "\"vcan1\"", "\"AK80-6\"", "\"AK80-9\"", "\"/tmp/x.csv\"", "\"a\\u0000b\""};
  switch (m.pick(6)) {
    case 0:
    case 1: return m.one_of(kFixed);
    case 2: return std::to_string(m.any_double());
    case 3: {  // another line's value
      const std::string& line = m.one_of(lines);
      const std::size_t eq = line.find('=');
      return eq == std::string::npos ? line : line.substr(eq + 1);
    }
    case 4: {  // a long string
      const std::size_t n = m.size_up_to(100'000);
      return m.pick(2) ? "\"" + repeated("a", n) + "\"" : "\"" + repeated("\xc3\xa9", n / 2) + "\"";
    }
    default: {  // deep arrays
      const std::size_t depth = m.size_up_to(4096);
      return repeated("[", depth) + "1.0" + repeated("]", depth);
    }
  }
}

std::vector<std::string> lines_of(const std::string& text) {
  std::vector<std::string> out;
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);) out.push_back(line);
  return out;
}

bool is_header(const std::string& line) { return !line.empty() && line[0] == '['; }

// The lines of the table whose header is at lines[h]: [h, end).
std::size_t table_end(const std::vector<std::string>& lines, std::size_t h) {
  std::size_t end = h + 1;
  while (end < lines.size() && !is_header(lines[end])) ++end;
  return end;
}

std::string joined(const std::vector<std::string>& lines) {
  std::string out;
  for (const std::string& l : lines) out += l + "\n";
  return out;
}

// One edit that knows TOML's lines: a value, a key or a table given again, out of place or new.
void edit_toml(Mutator& m, std::string& s) {
  std::vector<std::string> lines = lines_of(s);
  std::vector<std::size_t> keys, headers;
  for (std::size_t i = 0; i < lines.size(); ++i) {
    if (is_header(lines[i])) headers.push_back(i);
    else if (!lines[i].empty() && lines[i][0] != '#' && lines[i].find('=') != std::string::npos) keys.push_back(i);
  }
  if (keys.empty() || headers.empty()) return m.edit_bytes(s);
  static const std::string kHeaders[] = {"[joints]", "[[joints]]", "[joints.\"\xc3\xa9\xf0\x9f\x98\x80\"]", "[loop.x]",
                                         "[buses.\"\"]", "[joints.shoulder.controller.x]", "[a.b.c.d.e.f.g.h.i.j.k]",
                                         "[loop]", "[socket]", "[telemetry]", "[groups.g]", "[joints.shoulder"};
  const std::size_t key = keys[m.pick(keys.size())];
  const std::size_t header = headers[m.pick(headers.size())];
  switch (m.pick(7)) {
    case 0:
    case 1:  // a value swapped for another
      lines[key] = lines[key].substr(0, lines[key].find('=')) + "= " + toml_value(m, lines);
      break;
    case 2: {  // a key given twice, or moved to another table
      const std::string copy = lines[key];
      lines.insert(lines.begin() + static_cast<std::ptrdiff_t>(m.pick(lines.size() + 1)), copy);
      break;
    }
    case 3: {  // a table given twice
      const std::vector<std::string> table(lines.begin() + static_cast<std::ptrdiff_t>(header),
                                           lines.begin() + static_cast<std::ptrdiff_t>(table_end(lines, header)));
      lines.insert(lines.end(), table.begin(), table.end());
      break;
    }
    case 4:  // a line gone, or two swapped
      if (m.pick(2)) lines.erase(lines.begin() + static_cast<std::ptrdiff_t>(key));
      else std::swap(lines[key], lines[m.pick(lines.size())]);
      break;
    case 5:  // a header the schema does not have, or one that clashes
      lines.insert(lines.begin() + static_cast<std::ptrdiff_t>(m.pick(lines.size() + 1)), m.one_of(kHeaders));
      break;
    default: {  // a table copied under new names, many times (more joints than the loop takes)
      const std::vector<std::string> body(lines.begin() + static_cast<std::ptrdiff_t>(header + 1),
                                          lines.begin() + static_cast<std::ptrdiff_t>(table_end(lines, header)));
      const std::string name = lines[header].substr(0, lines[header].rfind(']'));
      for (std::size_t k = 0, n = m.size_up_to(2 * kMaxJoints); k < n; ++k) {
        lines.push_back(name + "_" + std::to_string(k) + "]");
        lines.insert(lines.end(), body.begin(), body.end());
      }
    }
  }
  s = joined(lines);
}

std::string next_config(Mutator& m) {
  std::string s = m.seed_input();
  if (m.pick(16) == 0) return s;
  for (std::uint64_t k = 0, edits = 1 + m.pick(4); k < edits; ++k) m.pick(2) ? edit_toml(m, s) : m.edit_bytes(s);
  if (s.size() > kMaxConfigBytes) s.resize(kMaxConfigBytes);
  return s;
}

// Empty, or the first documented invariant of a loaded config that does not hold.
std::string bad_config(const daemon::Config& c) {
  if (!(c.loop.rate_hz >= 1.0 && c.loop.rate_hz <= 20000.0)) return "loop.rate_hz " + std::to_string(c.loop.rate_hz);
  if (c.joints.empty() || c.joints.size() > kMaxJoints) return std::to_string(c.joints.size()) + " joints";
  std::set<std::string> joints, buses, interfaces;
  std::set<std::pair<std::string, std::uint32_t>> nodes;
  for (const daemon::BusConfig& b : c.buses) {
    if (!buses.insert(b.name).second) return "bus " + b.name + " twice";
    if (!interfaces.insert(b.interface).second) return "interface " + b.interface + " twice";
  }
  for (const daemon::JointConfig& j : c.joints) {
    const std::string who = "joint " + j.name + ": ";
    if (!joints.insert(j.name).second) return who + "twice";
    if (j.protocol == nullptr || c.find_bus(j.bus) == nullptr) return who + "no protocol or bus";
    if (j.node_id < j.protocol->node_id_min || j.node_id > j.protocol->node_id_max) return who + "node id out of range";
    if (!nodes.insert({j.bus, j.node_id}).second) return who + "node id used twice on its bus";
    if (!(std::isfinite(j.position_min_rad) && std::isfinite(j.position_max_rad) && j.position_min_rad < j.position_max_rad)) {
      return who + "position limits " + std::to_string(j.position_min_rad) + ", " + std::to_string(j.position_max_rad);
    }
    if (!(std::isfinite(j.velocity_limit_rad_s) && j.velocity_limit_rad_s > 0.0)) return who + "velocity_limit";
    if (!(std::isfinite(j.torque_limit_nm) && j.torque_limit_nm > 0.0)) return who + "torque_limit";
    if (j.initial_setpoint_rad && !(*j.initial_setpoint_rad >= j.position_min_rad && *j.initial_setpoint_rad <= j.position_max_rad)) {
      return who + "initial_setpoint outside the limits";
    }
  }
  std::set<std::size_t> grouped;
  for (const daemon::GroupConfig& g : c.groups) {
    for (const std::size_t i : g.indices) {
      if (i >= c.joints.size() || !grouped.insert(i).second || c.joints[i].group != g.name) {
        return "group " + g.name + ": joint index " + std::to_string(i);
      }
    }
  }
  try {  // what `servoloop check --json` prints
    if (json::parse(daemon::to_json(c, -1), nullptr, false).is_discarded()) return "to_json is not JSON";
  } catch (const std::exception& e) {
    return std::string("to_json threw ") + typeid(e).name() + ": " + e.what();
  }
  return {};
}

// A refusal's message: the problems, one a line, each quoting at most a short excerpt.
constexpr std::size_t kMaxMessageBytes = 64 * 1024;

TEST(FuzzInputs, ConfigTextIsAValidConfigOrAConfigErrorWithABoundedMessage) {
  report_deaths();
  const std::uint64_t seed = env_number("SERVOLOOP_FUZZ_SEED", kDefaultSeed) + 1;
  const std::uint64_t n = env_number("SERVOLOOP_FUZZ_INPUTS", kDefaultInputs);
  std::vector<std::string> corpus;
  for (const fs::path& dir : {fs::path(SERVOLOOP_TEST_DATA) / "configs", kRepo / "examples"}) {
    for (const auto& entry : fs::directory_iterator(dir)) {
      if (entry.path().extension() == ".toml") corpus.push_back(read_text(entry.path()));
    }
  }
  for (const std::string& s : raw_strings(kTests / "test_config.cpp")) {
    if (s.find('=') != std::string::npos) corpus.push_back(s);  // TOML, not the expected JSON
  }
  corpus.push_back(test::config_text());
  ASSERT_GT(corpus.size(), 12u);
  Mutator m(seed, corpus, kTomlTokens);
  Failures failures;
  std::uint64_t accepted = 0, refused = 0;
  std::size_t longest_message = 0;
  const auto t0 = std::chrono::steady_clock::now();
  std::string text;
  g_in_flight = {"config", 0, &text};
  for (std::uint64_t i = 0; i < n; ++i) {
    text = next_config(m);
    g_in_flight.index = i;
    std::string why;
    try {
      why = bad_config(daemon::parse_config(text, "fuzz.toml"));
      ++accepted;
    } catch (const ConfigError& e) {
      ++refused;
      const std::size_t size = std::string_view(e.what()).size();
      longest_message = std::max(longest_message, size);
      if (size == 0 || size > kMaxMessageBytes) why = "a ConfigError of " + std::to_string(size) + " bytes";
    } catch (const std::exception& e) {
      why = std::string("threw ") + typeid(e).name() + ": " + e.what();
    } catch (...) {
      why = "threw something that is not a std::exception";
    }
    if (!why.empty()) failures.add("config", seed, i, text, why);
  }
  g_in_flight.input = nullptr;
  print_figures("config texts", n, seed, seconds_since(t0), accepted, refused,
                "; " + std::to_string(corpus.size()) + " seeds, longest message " + std::to_string(longest_message) +
                    " bytes");
  EXPECT_EQ(failures.count, 0u) << failures.first;
  EXPECT_GT(accepted, n / 100) << "the run must reach the accepting paths";
}

}  // namespace
