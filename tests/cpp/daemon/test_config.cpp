// The config loader/validator: the shared example files (tests/data/configs, examples/), the
// defaults the brief specifies, every error class and the docs/config.md lockstep.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <limits>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "daemon/toml_guard.hpp"
#include "servoloop/core/error.hpp"
#include "servoloop/daemon/config.hpp"

namespace servoloop::daemon {
namespace {

namespace fs = std::filesystem;

const fs::path kData = fs::path(SERVOLOOP_TEST_DATA) / "configs";
const fs::path kRepo = fs::path(SERVOLOOP_TEST_DATA).parent_path().parent_path();

// Only the required keys (same content as tests/data/configs/valid_minimal.toml).
constexpr std::string_view kMinimal = R"(
[buses.can0]
interface = "vcan0"
[joints.shoulder]
bus = "can0"
protocol = "mit"
node_id = 1
model = "AK80-6"
torque_limit = 5.0
[joints.shoulder.controller]
type = "pid"
kp = 20
)";

std::string read_text(const fs::path& path) {
  std::ifstream in(path);
  std::ostringstream out;
  out << in.rdbuf();
  return out.str();
}

std::vector<fs::path> files(const fs::path& dir, std::string_view prefix) {
  std::vector<fs::path> out;
  for (const auto& entry : fs::directory_iterator(dir)) {
    const std::string name = entry.path().filename().string();
    if (name.starts_with(prefix) && entry.path().extension() == ".toml") out.push_back(entry.path());
  }
  std::sort(out.begin(), out.end());
  return out;
}

std::vector<std::string> lines_of(const std::string& text) {
  std::vector<std::string> out;
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);) out.push_back(line);
  return out;
}

// The message of the ConfigError that parsing throws; fails the test if nothing is thrown.
std::string error_of(std::string_view text, std::string_view source = "<string>", const ParseOptions& options = {}) {
  try {
    parse_config(text, source, options);
  } catch (const ConfigError& e) {
    return e.what();
  }
  ADD_FAILURE() << "no ConfigError for:\n" << text;
  return {};
}

// Sets (or, with nullptr, unsets) an environment variable for one test and restores it after.
class EnvGuard {
 public:
  EnvGuard(const char* name, const char* value) : name_(name) {
    if (const char* old = std::getenv(name)) old_ = old;
    set(value);
  }
  ~EnvGuard() { set(old_ ? old_->c_str() : nullptr); }
  EnvGuard(const EnvGuard&) = delete;
  EnvGuard& operator=(const EnvGuard&) = delete;
  void set(const char* value) {
    if (value != nullptr) {
      ::setenv(name_, value, 1);
    } else {
      ::unsetenv(name_);
    }
  }

 private:
  const char* name_;
  std::optional<std::string> old_;
};

// kMinimal with one more line appended to a table: "[loop]\nrate_hz = 0" style edits.
std::string minimal_with(std::string_view extra) { return std::string(kMinimal) + std::string(extra) + "\n"; }

// --- the shared files ------------------------------------------------------------------------

/// One `# expect: COL: text` comment: an error at (line, COL) whose message starts with text.
struct Expectation {
  std::size_t line;
  std::string text;  // "COL: key.path: message..."
};

// A comment on a line with a key refers to that line; one on its own line to the next line that
// is not a comment. The summary line must count exactly the expectations: no error missing, none
// extra. tests/python/test_config.py reads the files the same way.
std::vector<Expectation> expectations(const fs::path& file) {
  const std::vector<std::string> lines = lines_of(read_text(file));
  std::vector<Expectation> out;
  std::vector<std::string> pending;
  constexpr std::string_view kTag = "# expect: ";
  for (std::size_t i = 0; i < lines.size(); ++i) {
    const std::string& line = lines[i];
    const std::size_t tag = line.find(kTag);
    const bool comment_only = line.find_first_not_of(' ') == line.find('#') && line.find('#') != std::string::npos;
    if (tag != std::string::npos && comment_only) {
      pending.push_back(line.substr(tag + kTag.size()));
      continue;
    }
    if (comment_only) continue;
    for (std::string& p : pending) out.push_back({i + 1, std::move(p)});
    pending.clear();
    if (tag != std::string::npos) out.push_back({i + 1, line.substr(tag + kTag.size())});
  }
  return out;
}

TEST(ConfigFiles, EveryValidFileAndExampleLoads) {
  std::vector<fs::path> all = files(kData, "valid_");
  const std::vector<fs::path> examples = files(kRepo / "examples", "");
  all.insert(all.end(), examples.begin(), examples.end());
  ASSERT_GE(all.size(), 3u);  // valid_minimal, valid_full, examples/one_joint
  for (const fs::path& file : all) {
    SCOPED_TRACE(file.string());
    EXPECT_NO_THROW({
      const Config c = load_config_file(file);
      EXPECT_FALSE(c.joints.empty());
      EXPECT_EQ(c.source_path, file);
    });
  }
}

TEST(ConfigFiles, EveryInvalidFileReportsExactlyItsExpectedErrors) {
  const std::vector<fs::path> invalid = files(kData, "invalid_");
  ASSERT_GE(invalid.size(), 6u);
  for (const fs::path& file : invalid) {
    SCOPED_TRACE(file.string());
    const std::vector<Expectation> expected = expectations(file);
    ASSERT_FALSE(expected.empty()) << "no # expect: comments";
    std::string message;
    try {
      load_config_file(file);
      ADD_FAILURE() << "loaded without error";
      continue;
    } catch (const ConfigError& e) {
      message = e.what();
    }
    const std::vector<std::string> lines = lines_of(message);
    const std::string n = std::to_string(expected.size());
    EXPECT_EQ(lines.front(), n + (expected.size() == 1 ? " error in " : " errors in ") + file.string());
    EXPECT_EQ(lines.size(), expected.size() + 1) << message;
    for (const Expectation& e : expected) {
      const std::string prefix = file.string() + ":" + std::to_string(e.line) + ":" + e.text;
      const bool found = std::any_of(lines.begin() + 1, lines.end(),
                                     [&](const std::string& l) { return l.starts_with(prefix); });
      EXPECT_TRUE(found) << "missing: " << prefix << "\nin:\n" << message;
    }
  }
}

// --- values ----------------------------------------------------------------------------------

TEST(ConfigValues, DefaultsAreTheDocumentedOnes) {
  const EnvGuard env("SERVOLOOP_RUNTIME_DIR", nullptr);
  const Config c = parse_config(kMinimal);
  EXPECT_EQ(c.source_path, fs::path("<string>"));
  EXPECT_EQ(c.loop.rate_hz, 1000.0);
  EXPECT_EQ(c.loop.priority, 80);
  EXPECT_EQ(c.loop.cpu, -1);
  EXPECT_TRUE(c.loop.lock_memory);
  EXPECT_EQ(c.loop.feedback_timeout_ms, 20u);
  EXPECT_EQ(c.loop.overrun_limit, 10u);
  EXPECT_EQ(c.socket.path, fs::path("/run/servoloop/servoloopd.sock"));
  EXPECT_EQ(c.socket.mode, 0660u);
  EXPECT_TRUE(c.telemetry.csv.empty());
  EXPECT_EQ(c.telemetry.ring_capacity, 16384u);
  EXPECT_EQ(c.telemetry.decimation, 1u);
  ASSERT_EQ(c.buses.size(), 1u);
  EXPECT_EQ(c.buses[0].name, "can0");
  EXPECT_EQ(c.buses[0].interface, "vcan0");
  EXPECT_FALSE(c.buses[0].fd);
  ASSERT_EQ(c.joints.size(), 1u);
  const JointConfig& j = c.joints[0];
  EXPECT_EQ(j.name, "shoulder");
  EXPECT_EQ(j.bus, "can0");
  EXPECT_EQ(j.protocol->name, "mit");
  EXPECT_EQ(j.node_id, 1u);
  EXPECT_EQ(j.model, "AK80-6");
  EXPECT_EQ(j.position_min_rad, -12.5);
  EXPECT_EQ(j.position_max_rad, 12.5);
  EXPECT_EQ(j.velocity_limit_rad_s, 50.0);
  EXPECT_EQ(j.torque_limit_nm, 5.0);
  EXPECT_FALSE(j.initial_setpoint_rad.has_value());
  EXPECT_EQ(j.controller.type, ControllerType::kPid);
  const control::PidJointOptions& p = j.controller.pid;
  EXPECT_EQ(p.kp, 20.0);
  EXPECT_EQ(p.ki, 0.0);
  EXPECT_EQ(p.kd, 0.0);
  EXPECT_EQ(p.tf, 0.0);
  EXPECT_EQ(p.derivative, DerivativeMode::kMeasured);
  EXPECT_EQ(p.anti_windup, AntiWindup::kClamp);
  EXPECT_EQ(p.tt, 0.0);
  EXPECT_EQ(p.integral_limit, std::numeric_limits<double>::infinity());
  EXPECT_EQ(p.b, 1.0);
  EXPECT_EQ(p.c, 0.0);
  EXPECT_EQ(p.derivative_window, 3u);
  EXPECT_EQ(p.torque_rate_limit_nm_s, std::numeric_limits<double>::infinity());
  EXPECT_EQ(p.deadband_rad, 0.0);
  EXPECT_FALSE(p.continuous);
  EXPECT_FALSE(j.trajectory.has_value());
  EXPECT_TRUE(c.warnings.empty());
}

TEST(ConfigValues, EveryKeyIsReadAndJointsKeepFileOrder) {
  const fs::path file = kData / "valid_full.toml";
  const Config c = load_config_file(file);
  EXPECT_EQ(c.loop.rate_hz, 1200.5);
  EXPECT_EQ(c.loop.priority, 42);
  EXPECT_EQ(c.loop.cpu, 3);
  EXPECT_FALSE(c.loop.lock_memory);
  EXPECT_EQ(c.loop.feedback_timeout_ms, 7u);
  EXPECT_EQ(c.loop.overrun_limit, 3u);
  EXPECT_EQ(c.socket.path, fs::absolute(kData / "run/test.sock").lexically_normal());
  EXPECT_EQ(c.socket.mode, 0600u);
  EXPECT_EQ(c.telemetry.csv, fs::path("/tmp/servoloop-full.csv"));
  EXPECT_EQ(c.telemetry.ring_capacity, 1000u);
  EXPECT_EQ(c.telemetry.decimation, 4u);
  ASSERT_EQ(c.buses.size(), 2u);
  EXPECT_EQ(c.buses[0].name, "right");  // file order, not alphabetical
  EXPECT_TRUE(c.buses[0].fd);
  EXPECT_EQ(c.buses[0].bitrate, 500000u);
  EXPECT_EQ(c.buses[0].data_bitrate, 2000000u);
  EXPECT_EQ(c.buses[0].max_load_percent, 75.0);
  EXPECT_EQ(c.buses[1].name, "left");
  EXPECT_EQ(c.buses[1].bitrate, 1000000u);
  EXPECT_EQ(c.buses[1].data_bitrate, 0u);
  EXPECT_EQ(c.buses[1].max_load_percent, 90.0);
  ASSERT_EQ(c.joints.size(), 3u);
  EXPECT_EQ(c.joints[0].name, "zeta");
  EXPECT_EQ(c.joints[1].name, "alpha");
  EXPECT_EQ(c.joints[2].name, "mid");
  const JointConfig& z = c.joints[0];
  EXPECT_EQ(z.bus, "right");
  EXPECT_EQ(z.node_id, 127u);
  EXPECT_EQ(z.model, "AK10-9");
  EXPECT_EQ(z.position_min_rad, -1.0);
  EXPECT_EQ(z.position_max_rad, 2.5);
  EXPECT_EQ(z.velocity_limit_rad_s, 7.0);
  EXPECT_EQ(z.torque_limit_nm, 12.5);
  EXPECT_EQ(z.initial_setpoint_rad, 0.25);
  const control::PidJointOptions& p = z.controller.pid;
  EXPECT_EQ(p.kp, 150.0);
  EXPECT_EQ(p.ki, 3.5);
  EXPECT_EQ(p.kd, 2.25);
  EXPECT_EQ(p.tf, 0.001);
  EXPECT_EQ(p.derivative, DerivativeMode::kFiltered);
  EXPECT_EQ(p.anti_windup, AntiWindup::kBackCalculation);
  EXPECT_EQ(p.tt, 0.05);
  EXPECT_EQ(p.integral_limit, 4.0);
  EXPECT_EQ(p.b, 0.5);
  EXPECT_EQ(p.c, 0.25);
  EXPECT_EQ(p.torque_rate_limit_nm_s, 500.0);
  EXPECT_EQ(p.deadband_rad, 0.002);
  EXPECT_TRUE(p.continuous);
  ASSERT_TRUE(z.trajectory.has_value());
  EXPECT_EQ(z.trajectory->max_velocity, 3.5);
  EXPECT_EQ(z.trajectory->max_acceleration, 20.0);
  EXPECT_EQ(z.trajectory->max_jerk, 400.0);
  EXPECT_EQ(c.joints[1].controller.pid.derivative, DerivativeMode::kMovingAverage);
  EXPECT_EQ(c.joints[1].controller.pid.derivative_window, 1u);
  EXPECT_FALSE(c.joints[1].trajectory.has_value());
  EXPECT_TRUE(c.warnings.empty());
  EXPECT_EQ(c.joints[1].torque_limit_nm, 10.0);
  EXPECT_EQ(c.joints[1].initial_setpoint_rad, -12.5);
  EXPECT_EQ(c.joints[1].controller.pid.anti_windup, AntiWindup::kNone);

  ASSERT_NE(c.find_joint("mid"), nullptr);
  EXPECT_EQ(c.find_joint("mid")->node_id, 5u);
  EXPECT_EQ(c.find_joint("nope"), nullptr);
  ASSERT_NE(c.find_bus("left"), nullptr);
  EXPECT_EQ(c.find_bus("left")->interface, "vcan0");
  EXPECT_EQ(c.find_bus("vcan0"), nullptr);
}

TEST(ConfigValues, BoundariesAreInclusiveWhereDocumented) {
  // A 20 kHz MIT joint needs 5.4 times what a 1 Mbit/s bus carries: allowed, said, for simulation.
  std::string text = minimal_with("[loop]\nrate_hz = 20000\npriority = 0\ncpu = 1023\n"
                                  "feedback_timeout_ms = 100000\n[telemetry]\nring_capacity = 16");
  text.replace(text.find("interface = \"vcan0\"\n"), 19, "interface = \"vcan0\"\nmax_load_percent = 1000\n");
  const Config c = parse_config(text);
  EXPECT_EQ(c.buses[0].max_load_percent, 1000.0);
  ASSERT_EQ(c.warnings.size(), 1u);
  EXPECT_NE(c.warnings[0].find("buses.can0.max_load_percent: 1000 plans more traffic than the bus can carry"),
            std::string::npos)
      << c.warnings[0];
  EXPECT_EQ(c.loop.rate_hz, 20000.0);
  EXPECT_EQ(c.loop.priority, 0);
  EXPECT_EQ(c.loop.cpu, 1023);
  EXPECT_EQ(c.loop.feedback_timeout_ms, 100000u);
  EXPECT_EQ(c.telemetry.ring_capacity, 16u);
  EXPECT_NE(error_of(minimal_with("[loop]\nrate_hz = 20000.5")).find("loop.rate_hz"), std::string::npos);
  EXPECT_NE(error_of(minimal_with("[loop]\nrate_hz = 0.999")).find("loop.rate_hz"), std::string::npos);
}

TEST(ConfigValues, SocketModeIsAnOctalString) {
  for (const auto& [text, mode] : {std::pair{"660", 0660u}, {"0600", 0600u}, {"0777", 0777u}, {"000", 0u}}) {
    SCOPED_TRACE(text);
    EXPECT_EQ(parse_config(minimal_with(std::string("[socket]\nmode = \"") + text + "\"")).socket.mode, mode);
  }
  for (const char* text : {"0o660", "1777", "66", "06600", "rw-rw----", "", "-660"}) {
    SCOPED_TRACE(text);
    EXPECT_NE(error_of(minimal_with(std::string("[socket]\nmode = \"") + text + "\"")).find("socket.mode"),
              std::string::npos);
  }
}

TEST(ConfigValues, SocketGroupsAreGroupNamesAndTheRateLimitIsPositive) {
  const Config c = parse_config(
      minimal_with("[socket]\ngroup = \"robot\"\nread_only_group = \"watch.ers\"\nmode = \"0666\"\n"
                   "max_requests_per_s = 100"));
  EXPECT_EQ(c.socket.group, "robot");
  EXPECT_EQ(c.socket.read_only_group, "watch.ers");
  EXPECT_EQ(c.socket.max_requests_per_s, 100u);
  EXPECT_TRUE(c.warnings.empty());
  const Config d = parse_config(kMinimal);
  EXPECT_EQ(d.socket.group, "");
  EXPECT_EQ(d.socket.read_only_group, "");
  EXPECT_EQ(d.socket.max_requests_per_s, 2000u);
  for (const char* bad : {"group = \"-robot\"", "group = \"robot team\"", "group = \"\"", "read_only_group = 7",
                          "max_requests_per_s = 0", "max_requests_per_s = 2.5"}) {
    SCOPED_TRACE(bad);
    const std::string key = std::string(bad).substr(0, std::string(bad).find(' '));
    EXPECT_NE(error_of(minimal_with(std::string("[socket]\n") + bad)).find("socket." + key), std::string::npos);
  }
}

// Members of the read-only group connect through the mode's bits for others; without them the
// group is configured but cannot reach the socket: said at every start.
TEST(ConfigValues, AReadOnlyGroupWithoutOthersWriteBitOnTheSocketIsWarnedAbout) {
  const Config c = parse_config(minimal_with("[socket]\nread_only_group = \"users\""));
  ASSERT_EQ(c.warnings.size(), 1u);
  EXPECT_NE(c.warnings[0].find("socket.read_only_group: the socket's mode 0660 lets no one outside its owner and "
                               "socket.group connect"),
            std::string::npos)
      << c.warnings[0];
}

TEST(ConfigValues, DefaultSocketFollowsServoloopRuntimeDir) {
  EnvGuard env("SERVOLOOP_RUNTIME_DIR", "/tmp/servoloop-test-runtime");
  EXPECT_EQ(parse_config(kMinimal).socket.path, fs::path("/tmp/servoloop-test-runtime/servoloopd.sock"));
  EXPECT_EQ(default_socket_path(), fs::path("/tmp/servoloop-test-runtime/servoloopd.sock"));
  // An explicit path in the file wins over the variable.
  EXPECT_EQ(parse_config(minimal_with("[socket]\npath = \"/tmp/s.sock\"")).socket.path, fs::path("/tmp/s.sock"));
  env.set("");  // empty counts as unset
  EXPECT_EQ(parse_config(kMinimal).socket.path, fs::path("/run/servoloop/servoloopd.sock"));
  env.set(("/tmp/" + std::string(120, 'x')).c_str());
  EXPECT_NE(error_of(kMinimal).find("socket.path: the default socket path is too long"), std::string::npos);
}

TEST(ConfigValues, SocketPathMustFitSockaddrUn) {
  const std::string ok = "/" + std::string(106, 'a');  // 107 bytes + NUL = sizeof(sun_path)
  EXPECT_EQ(parse_config(minimal_with("[socket]\npath = \"" + ok + "\"")).socket.path, fs::path(ok));
  const std::string message = error_of(minimal_with("[socket]\npath = \"" + ok + "a\""));
  EXPECT_NE(message.find("socket.path: expected a string: a path of at most 107 bytes (sockaddr_un)"), std::string::npos)
      << message;
  EXPECT_NE(message.find("108 bytes"), std::string::npos) << message;
}

TEST(ConfigValues, RelativePathsFollowTheConfigFile) {
  const std::string text = minimal_with("[socket]\npath = \"s.sock\"\n[telemetry]\ncsv = \"../logs/run.csv\"");
  const Config as_written = parse_config(text);
  EXPECT_EQ(as_written.socket.path, fs::path("s.sock"));
  EXPECT_EQ(as_written.telemetry.csv, fs::path("../logs/run.csv"));
  ParseOptions options;
  options.base_dir = "/etc/servoloop/robots";
  const Config resolved = parse_config(text, "<string>", options);
  EXPECT_EQ(resolved.socket.path, fs::path("/etc/servoloop/robots/s.sock"));
  EXPECT_EQ(resolved.telemetry.csv, fs::path("/etc/servoloop/logs/run.csv"));
  const Config absolute = parse_config(minimal_with("[telemetry]\ncsv = \"/var/log/x.csv\""), "<string>", options);
  EXPECT_EQ(absolute.telemetry.csv, fs::path("/var/log/x.csv"));
}

// --- errors ----------------------------------------------------------------------------------

TEST(ConfigErrors, AllErrorsAreCollectedInFileOrder) {
  const std::string message = error_of(minimal_with("[loop]\npriority = 100\nrate_hz = 0\n"), "robot.toml");
  const std::vector<std::string> lines = lines_of(message);
  ASSERT_EQ(lines.size(), 3u) << message;
  EXPECT_EQ(lines[0], "2 errors in robot.toml");
  EXPECT_TRUE(lines[1].starts_with("robot.toml:14:12: loop.priority: ")) << lines[1];
  EXPECT_TRUE(lines[2].starts_with("robot.toml:15:11: loop.rate_hz: ")) << lines[2];
  EXPECT_EQ(lines_of(error_of(minimal_with("[loop]\ncpu = -5")))[0], "1 error in <string>");
}

TEST(ConfigErrors, UnknownKeySuggestsTheClosestKey) {
  const std::string message = error_of(minimal_with("[loop]\nfeedback_timeout = 3"));
  EXPECT_NE(message.find("<string>:14:1: loop.feedback_timeout: unknown key; did you mean \"feedback_timeout_ms\"? "
                         "accepted keys: rate_hz, priority, cpu, lock_memory, feedback_timeout_ms, overrun_limit"),
            std::string::npos)
      << message;
  // Nothing close: no suggestion, only the accepted keys.
  const std::string far = error_of(minimal_with("[loop]\nfrequency = 3"));
  EXPECT_EQ(far.find("did you mean"), std::string::npos) << far;
  EXPECT_NE(far.find("loop.frequency: unknown key; accepted keys:"), std::string::npos) << far;
}

TEST(ConfigErrors, WrongTypeAndRangeNameWhatWasFoundAndWhatIsAccepted) {
  EXPECT_NE(error_of(minimal_with("[loop]\nlock_memory = 1")).find(
                "loop.lock_memory: expected true or false, found integer 1"),
            std::string::npos);
  EXPECT_NE(error_of(minimal_with("[joints.shoulder.controller.kp]")).find("TOML syntax error"), std::string::npos);
  const std::string range = error_of(minimal_with("[telemetry]\ndecimation = 0"));
  EXPECT_NE(range.find("telemetry.decimation: expected an integer in 1 .. 1000000, found integer 0"), std::string::npos)
      << range;
  EXPECT_NE(error_of("loop = 5\n" + std::string(kMinimal)).find("<string>:1:8: loop: expected a table, found integer 5"),
            std::string::npos);
}

TEST(ConfigErrors, DuplicateNodeIdOnOneBusIsRejected) {
  const std::string two = minimal_with(R"([joints.elbow]
bus = "can0"
protocol = "mit"
node_id = 1
model = "AK80-6"
torque_limit = 5.0
[joints.elbow.controller]
type = "pid"
kp = 1)");
  const std::string message = error_of(two);
  EXPECT_NE(message.find("<string>:16:11: joints.elbow.node_id: expected an integer in 0 .. 127, unique per bus; mit and cia402: 1..127, odrive: 0..62, "
                         "found integer 1; already used on bus \"can0\" by joint \"shoulder\" (line 7)"),
            std::string::npos)
      << message;
}

TEST(ConfigErrors, UnknownBusListsTheDefinedOnes) {
  std::string text(kMinimal);
  text.replace(text.find("bus = \"can0\""), 12, "bus = \"cna0\"");
  const std::string message = error_of(text);
  EXPECT_NE(message.find("joints.shoulder.bus: expected a string: the name of a [buses.<name>] table, found string "
                         "\"cna0\"; did you mean \"can0\"? defined buses: can0"),
            std::string::npos)
      << message;
  const std::string no_buses = error_of(text.substr(text.find("[joints")));
  EXPECT_NE(no_buses.find("no bus is defined: add a [buses.<name>] table"), std::string::npos) << no_buses;
}

TEST(ConfigErrors, SyntaxErrorsCarryLineAndColumn) {
  const std::string message = error_of("[loop]\nrate_hz = 1000\npriority = = 3\n", "bad.toml");
  const std::vector<std::string> lines = lines_of(message);
  ASSERT_EQ(lines.size(), 2u) << message;
  EXPECT_EQ(lines[0], "1 error in bad.toml");
  EXPECT_TRUE(lines[1].starts_with("bad.toml:3:12: TOML syntax error: ")) << lines[1];
  // Broken UTF-8 and stray bytes are syntax errors, never a crash.
  EXPECT_NE(error_of("a = \"\xff\xfe\"\n").find("TOML syntax error"), std::string::npos);
  EXPECT_NE(error_of(std::string("a = 1\n\0\n", 8)).find("TOML syntax error"), std::string::npos);
}

TEST(ConfigErrors, NoJointsIsAnError) {
  EXPECT_EQ(error_of(""), "1 error in <string>\n<string>:1:1: joints: expected at least one [joints.<name>] table, found none");
  EXPECT_NE(error_of("[buses.can0]\ninterface = \"vcan0\"\n").find("joints: expected at least one"), std::string::npos);
}

// What toml++ 3.3.0 would not refuse cleanly (undefined behaviour, an assertion; found by the
// fuzzer, docs/fuzzing.md) is refused before it reads the text; strings and comments may still
// hold any character, and arrays may still start a line with '['.
TEST(ConfigErrors, TextTomlPlusPlusMishandlesIsRefusedFirstWithItsPlace) {
  const std::string accent = error_of(minimal_with("[loop]\nrate_hz \xc3\xa9= 1"));
  EXPECT_NE(accent.find(":14:9: TOML syntax error: a non-ASCII character outside a string or a comment"),
            std::string::npos)
      << accent;
  for (const char* header : {"[", "[[=", "[[[a]]]", "[ [a]]", "[\t=x]"}) {
    SCOPED_TRACE(header);
    const std::string message = error_of(minimal_with(header));
    EXPECT_NE(message.find(":13:"), std::string::npos) << message;
    EXPECT_NE(message.find("TOML syntax error: a table header needs a key after its '['"), std::string::npos)
        << message;
  }
  for (const auto& [text, message] :
       {std::pair{"[loop]\nx = [1, }", "'}' closes an array (expected ']')"},
        std::pair{"[loop]\nx = { a = [1] ]", "']' closes an inline table (expected '}')"},
        std::pair{"[loop]\nx = [\v1]", "a control character (U+000B) outside a string or a comment"},
        std::pair{"[loop]\nx = [1,\r2]", "a control character (U+000D) outside a string or a comment"},
        // toml++ reads a bare value on through a glued quote, into its unsafe whitespace test.
        std::pair{"[loop]\nrate_hz = 8\"\xc3\xa9\"", "a quote right after a bare key or value (8\")"}}) {
    SCOPED_TRACE(text);
    const std::string got = error_of(minimal_with(text));
    EXPECT_NE(got.find(std::string(":14:") ), std::string::npos) << got;
    EXPECT_NE(got.find(std::string("TOML syntax error: ") + message), std::string::npos) << got;
  }
  EXPECT_NO_THROW(parse_config(std::string(minimal_with("[loop]\r\nrate_hz = 500\r\n"))));
  const Config ok = parse_config(
      minimal_with("# caf\xc3\xa9 \xe2\x80\x94 any comment\n[telemetry]\ncsv = \"/tmp/jos\xc3\xa9 [1].csv\""));
  EXPECT_EQ(ok.telemetry.csv, fs::path("/tmp/jos\xc3\xa9 [1].csv"));
  EXPECT_EQ(detail::toml_guard("a = [\n  [1, 2],\n  [3, 4],\n]\nb = '''x\n[\n'''\nc = \"\\\"[\"\n"), std::nullopt);
  EXPECT_EQ(detail::toml_guard("a.\"b\" = 1\n[x.\"y\".z]\nc = {d=\"e\",f=[\"g\"],'h'=1}\n"), std::nullopt)
      << "quotes after a dot, an equals sign, a brace, a bracket or a comma open strings";
}

TEST(ConfigErrors, AtMostSixteenJoints) {
  // At 200 Hz, sixteen MIT joints take 86 % of one 1 Mbit/s bus.
  std::string text = "[loop]\nrate_hz = 200\n[buses.can0]\ninterface = \"vcan0\"\n";
  auto add_joint = [&text](int i) {
    text += "[joints.j" + std::to_string(i) + "]\nbus = \"can0\"\nprotocol = \"mit\"\nnode_id = " +
            std::to_string(i) + "\nmodel = \"AK80-6\"\ntorque_limit = 1.0\n[joints.j" + std::to_string(i) +
            ".controller]\ntype = \"pid\"\nkp = 1.0\n";
  };
  for (int i = 1; i <= 16; ++i) add_joint(i);
  EXPECT_EQ(parse_config(text).joints.size(), 16u);
  add_joint(17);
  const std::string message = error_of(text);
  EXPECT_NE(message.find("joints: expected at most 16 joints (the telemetry record's capacity), found 17"),
            std::string::npos)
      << message;
}

TEST(ConfigErrors, MissingOrUnreadableFileIsNamed) {
  const fs::path missing = kData / "no_such_file.toml";
  try {
    load_config_file(missing);
    FAIL() << "no ConfigError";
  } catch (const ConfigError& e) {
    EXPECT_EQ(std::string(e.what()), missing.string() + ": cannot read config file: No such file or directory");
  }
  try {
    load_config_file(kData);
    FAIL() << "no ConfigError";
  } catch (const ConfigError& e) {
    EXPECT_EQ(std::string(e.what()), kData.string() + ": cannot read config file: is a directory");
  }
}

TEST(ConfigErrors, KnownModelsHookChecksTheModelName) {
  ParseOptions options;
  options.known_models = [](const drivers::ProtocolInfo& p) {
    return p.name == "mit" ? std::vector<std::string>{"AK10-9", "AK80-6", "AK80-9"} : std::vector<std::string>{};
  };
  EXPECT_NO_THROW(parse_config(kMinimal, "<string>", options));
  std::string text(kMinimal);
  text.replace(text.find("AK80-6"), 6, "ak80-6");
  const std::string message = error_of(text, "<string>", options);
  EXPECT_NE(message.find("joints.shoulder.model: expected a string: a drive model name such as \"AK80-6\", found "
                         "string \"ak80-6\"; unknown model for protocol mit; did you mean \"AK80-6\"? "
                         "known models: AK10-9, AK80-6, AK80-9"),
            std::string::npos)
      << message;
  // Without the hook the protocol's own catalogue (drivers::protocols()) decides: the file is
  // refused when it is loaded, not when the daemon builds the drive.
  EXPECT_NE(error_of(text).find("unknown model for protocol mit; did you mean \"AK80-6\"? known models: AK10-9, "
                                "AK60-6, AK70-10, AK80-6, AK80-9, AK80-64, AK80-6-V1.1, AK80-9-V1.1, MiniCheetah"),
            std::string::npos)
      << error_of(text);
}

// --- warnings --------------------------------------------------------------------------------

TEST(ConfigWarnings, SuspiciousButLegalSettingsAreReported) {
  const Config c = parse_config(
      minimal_with("tt = 0.1\nkd = 1.0\nderivative = \"filtered\"\n[buses.spare]\ninterface = \"vcan9\""), "w.toml");
  ASSERT_EQ(c.warnings.size(), 3u);
  EXPECT_EQ(c.warnings[0], "w.toml:13:6: joints.shoulder.controller.tt: has no effect unless anti_windup = "
                           "\"back_calculation\"");
  EXPECT_TRUE(c.warnings[1].starts_with("w.toml:15:14: joints.shoulder.controller.derivative: position is "
                                        "differentiated without a filter"))
      << c.warnings[1];
  EXPECT_EQ(c.warnings[2], "w.toml:16:8: buses.spare: no joint uses this bus");
}

TEST(ConfigWarnings, IneffectiveWindowAndFastTrajectoryAreReported) {
  const Config c = parse_config(minimal_with("derivative_window = 3\n[joints.shoulder.trajectory]\n"
                                             "max_velocity = 60.0\nmax_acceleration = 1\nmax_jerk = 1"),
                                "w.toml");
  ASSERT_EQ(c.warnings.size(), 2u);
  EXPECT_EQ(c.warnings[0], "w.toml:13:21: joints.shoulder.controller.derivative_window: has no effect unless "
                           "derivative = \"moving_average\"");
  EXPECT_EQ(c.warnings[1], "w.toml:15:16: joints.shoulder.trajectory.max_velocity: above the joint's "
                           "velocity_limit (50.0 rad/s): a joint that follows the setpoint trips the supervisor");
  EXPECT_TRUE(parse_config(minimal_with("derivative = \"moving_average\"\nderivative_window = 3")).warnings.empty());
}

TEST(ConfigErrors, TrajectoryTableNeedsEveryLimit) {
  const std::string message = error_of(minimal_with("[joints.shoulder.trajectory]\nmax_jerk = 5"));
  EXPECT_TRUE(message.starts_with("2 errors in <string>\n")) << message;
  EXPECT_NE(message.find("joints.shoulder.trajectory.max_velocity: required key missing; expected a number > 0 "
                         "[rad/s]"),
            std::string::npos)
      << message;
  EXPECT_NE(message.find("joints.shoulder.trajectory.max_acceleration: required key missing"), std::string::npos)
      << message;
  std::string not_a_table(kMinimal);
  not_a_table.insert(not_a_table.find("[joints.shoulder.controller]"), "trajectory = 1\n");
  EXPECT_NE(error_of(not_a_table).find("joints.shoulder.trajectory: expected a table, found integer 1"),
            std::string::npos)
      << error_of(not_a_table);
}

// [joints.<name>.sim]: optional plant keys for --simulate; absent ones stay empty (the protocol's).
TEST(ConfigSim, PlantKeysAreOptionalAndCheckedLikeEveryTable) {
  const Config c = parse_config(minimal_with("[joints.shoulder.sim]\nload_inertia = 0.02\nposition = -0.5\nlatency = 40"));
  const SimConfig& sim = c.joints[0].sim;
  EXPECT_EQ(sim.load_inertia_kg_m2, 0.02);
  EXPECT_EQ(sim.position_rad, -0.5);
  EXPECT_EQ(sim.latency_us, 40.0);
  EXPECT_FALSE(sim.inertia_kg_m2 || sim.viscous_nm_s_per_rad || sim.coulomb_nm || sim.torque_limit_nm);
  EXPECT_TRUE(c.warnings.empty());
  const std::string json = to_json(c, -1);
  EXPECT_NE(json.find(R"("sim":{"inertia":null,"load_inertia":0.02,"viscous":null,"coulomb":null,)"
                      R"("torque_limit":null,"position":-0.5,"latency":40.0})"),
            std::string::npos)
      << json;
  EXPECT_FALSE(parse_config(kMinimal).joints[0].sim.position_rad);

  const std::string bad = error_of(minimal_with("[joints.shoulder.sim]\nviscous = -1\nlatency = 200000"), "r.toml");
  EXPECT_TRUE(bad.starts_with("2 errors in r.toml\n")) << bad;
  EXPECT_NE(bad.find("r.toml:14:11: joints.shoulder.sim.viscous: expected a number >= 0 [N m s/rad], found integer -1"),
            std::string::npos)
      << bad;
  EXPECT_NE(bad.find("r.toml:15:11: joints.shoulder.sim.latency: expected a number in 0 .. 100000 [us], found integer 200000"),
            std::string::npos)
      << bad;
  const std::string torque = error_of(minimal_with("[joints.shoulder.sim]\ntorque_limit = 0"));
  EXPECT_NE(torque.find("<string>:14:16: joints.shoulder.sim.torque_limit: expected a number > 0 [N m]"),
            std::string::npos)
      << torque;
  const std::string gear = error_of(minimal_with("[joints.shoulder.sim]\nload_inertai = 0.1\ngear = 2"));
  EXPECT_NE(gear.find("<string>:14:1: joints.shoulder.sim.load_inertai: unknown key; did you mean \"load_inertia\"? "
                      "accepted keys: inertia, load_inertia, viscous, coulomb, torque_limit, position, latency"),
            std::string::npos)
      << gear;
  EXPECT_NE(gear.find("<string>:15:1: joints.shoulder.sim.gear: unknown key"), std::string::npos) << gear;
}

// --- JSON and the reference ------------------------------------------------------------------

TEST(ConfigJson, NormalizedDocumentMirrorsTheSchema) {
  const std::string json = to_json(parse_config(kMinimal), -1);
  EXPECT_EQ(json.find('\n'), std::string::npos);
  EXPECT_TRUE(json.starts_with(R"({"loop":{"rate_hz":1000.0,"priority":80,"cpu":-1,"lock_memory":true,)")) << json;
  EXPECT_NE(json.find(R"("joints":{"shoulder":{"bus":"can0","protocol":"mit","node_id":1,"model":"AK80-6",)"
                      R"("drive":{"gear_ratio":1.0,"increments_per_rev":65536.0,"rated_torque":1.0,"heartbeat_ms":100,"timeout_ms":50,)"
                      R"("firmware":"0.6.10","hardware":"6.2.0","watchdog_timeout_endpoint":200,"enable_watchdog_endpoint":201,)"
                         R"("pos_gain_endpoint":384,"vel_gain_endpoint":385,"vel_integrator_gain_endpoint":386},)"
                      R"("position_limits":[-12.5,12.5],"velocity_limit":50.0,"torque_limit":5.0,)"
                      R"("initial_setpoint":"hold","controller":{"type":"pid","kp":20.0,)"),
            std::string::npos)
      << json;
  // The PID keys in their describe() order (control/pid_controller.hpp), the window beside its mode.
  EXPECT_NE(json.find(R"("derivative":"measured","derivative_window":3,"anti_windup":"clamp",)"), std::string::npos)
      << json;
  EXPECT_NE(json.find(R"("integral_limit":null)"), std::string::npos) << json;
  EXPECT_NE(json.find(R"("mode":"0660")"), std::string::npos) << json;
  EXPECT_NE(json.find(R"("csv":null)"), std::string::npos) << json;
  EXPECT_NE(json.find(R"("c":0.0,"torque_rate_limit":null,"deadband":0.0,)"
                      R"("continuous":false},"trajectory":null,"observer":null,"fault":{"reaction":"damp",)"),
            std::string::npos)
      << json;
  const std::string shaped = to_json(
      parse_config(minimal_with("[joints.shoulder.trajectory]\nmax_velocity = 2\nmax_acceleration = 8\n"
                                "max_jerk = 64")),
      -1);
  EXPECT_NE(shaped.find(R"("trajectory":{"max_velocity":2.0,"max_acceleration":8.0,"max_jerk":64.0})"),
            std::string::npos)
      << shaped;
}

// The reference tables in docs/config.md must be what the schema generates. With
// SERVOLOOP_UPDATE_DOCS=1 the test rewrites them instead of failing.
TEST(ConfigReference, DocsTablesAreGeneratedFromTheSchema) {
  const fs::path doc = kRepo / "docs" / "config.md";
  const std::string text = read_text(doc);
  constexpr std::string_view kBegin = "<!-- BEGIN GENERATED REFERENCE -->\n";
  constexpr std::string_view kEnd = "<!-- END GENERATED REFERENCE -->";
  const std::size_t begin = text.find(kBegin);
  const std::size_t end = text.find(kEnd);
  ASSERT_NE(begin, std::string::npos);
  ASSERT_NE(end, std::string::npos);
  const std::size_t body = begin + kBegin.size();
  const std::string generated = config_reference_markdown();
  if (std::getenv("SERVOLOOP_UPDATE_DOCS") != nullptr) {
    std::ofstream(doc) << text.substr(0, body) << generated << text.substr(end);
    GTEST_SKIP() << "rewrote " << doc;
  }
  EXPECT_EQ(text.substr(body, end - body), generated)
      << "docs/config.md is out of date: rerun with SERVOLOOP_UPDATE_DOCS=1";
  for (const ConfigKeyInfo& key : config_schema()) {
    EXPECT_NE(text.find("`" + key.path + "`"), std::string::npos) << key.path;
  }
}

TEST(ConfigReference, SchemaListsEveryKeyWithItsDefault) {
  const std::vector<ConfigKeyInfo> keys = config_schema();
  auto find = [&keys](std::string_view path) -> const ConfigKeyInfo* {
    for (const ConfigKeyInfo& k : keys) {
      if (k.path == path) return &k;
    }
    return nullptr;
  };
  // root, loop, socket, telemetry, bus, joint, drive, pid, observer, group, state feedback, dynamics,
  // drive-side, fault, trajectory, sim
  ASSERT_EQ(keys.size(), 6u + 11u + 8u + 3u + 7u + 14u + 12u + 15u + 5u + 2u + 7u + 6u + 8u + 10u + 3u + 7u);
  ASSERT_NE(find("loop.rate_hz"), nullptr);
  EXPECT_EQ(find("loop.rate_hz")->default_value, "1000.0");
  EXPECT_EQ(find("loop.rate_hz")->accepted, "a number in 1 .. 20000 [Hz]");
  EXPECT_EQ(find("socket.mode")->default_value, "\"0660\"");
  EXPECT_EQ(find("joints.<name>.position_limits")->default_value, "[-12.5, 12.5]");
  EXPECT_EQ(find("joints.<name>.torque_limit")->default_value, "required");
  EXPECT_EQ(find("joints.<name>.controller.integral_limit")->default_value, "inf");
  EXPECT_EQ(find("joints.<name>.controller.anti_windup")->default_value, "\"clamp\"");
  EXPECT_EQ(find("joints.<name>.controller.derivative_window")->default_value, "3");
  EXPECT_EQ(find("joints.<name>.controller.torque_rate_limit")->default_value, "inf");
  EXPECT_EQ(find("joints.<name>.controller.deadband")->default_value, "0.0");
  EXPECT_EQ(find("joints.<name>.controller.continuous")->default_value, "false");
  EXPECT_EQ(find("joints.<name>.trajectory")->default_value, "none (setpoints used as sent)");
  EXPECT_EQ(find("joints.<name>.trajectory.max_jerk")->default_value, "required");
  EXPECT_EQ(find("joints.<name>.trajectory.max_jerk")->accepted, "a number > 0 [rad/s^3]");
  ASSERT_NE(find("joints.<name>.sim.latency"), nullptr);
  EXPECT_EQ(find("joints.<name>.sim.latency")->accepted, "a number in 0 .. 100000 [us]");
  EXPECT_EQ(find("joints.<name>.sim.inertia")->default_value, "the protocol's (docs/simulator.md)");
}

TEST(ConfigEnums, NamesAreTheTomlSpellings) {
  EXPECT_EQ(drivers::find_protocol("mit")->name, "mit");
  EXPECT_EQ(to_string(ControllerType::kPid), "pid");
  EXPECT_EQ(to_string(DerivativeMode::kFiltered), "filtered");
  EXPECT_EQ(to_string(AntiWindup::kBackCalculation), "back_calculation");
}

// The TOML choices are indexed by the control:: enums: each must be that enum's own spelling.
TEST(ConfigEnums, ChoicesAreTheControlSpellingsInEnumOrder) {
  for (std::size_t i = 0; i < kDerivativeModeNames.size(); ++i) {
    const auto mode = static_cast<DerivativeMode>(i);
    EXPECT_EQ(kDerivativeModeNames[i], control::to_string(mode));
    EXPECT_EQ(control::parse_derivative_mode(kDerivativeModeNames[i]), mode);
  }
  for (std::size_t i = 0; i < kAntiWindupNames.size(); ++i) {
    const auto mode = static_cast<AntiWindup>(i);
    EXPECT_EQ(kAntiWindupNames[i], control::to_string(mode));
    EXPECT_EQ(control::parse_anti_windup(kAntiWindupNames[i]), mode);
  }
}

}  // namespace
}  // namespace servoloop::daemon
