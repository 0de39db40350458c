// servoloop-sim: simulated MIT-mode actuators answering on a SocketCAN interface (usually vcan).
//
//   servoloop-sim --bus vcan0 --motor id=1,model=AK80-6[,key=value...] [--motor ...]
//                 [--substep-us 100] [--duration S] [--state-file PATH] [--verbose]
//
// Prints "servoloop-sim: ready on IFACE (motors: N)" once it answers, and on exit (SIGINT,
// SIGTERM, --duration) one JSON line with every motor's final state and counters. SIGUSR1 writes
// the same JSON to --state-file without stopping. Bad options: a message naming the option and
// what is accepted, exit status 2. See docs/simulator.md.
#include <signal.h>

#include <atomic>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <exception>
#include <fstream>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "servoloop/can/socketcan_bus.hpp"
#include "servoloop/core/error.hpp"
#include "servoloop/core/time.hpp"
#include "servoloop/sim/sim_config.hpp"
#include "servoloop/sim/sim_runner.hpp"

namespace {

using servoloop::sim::MotorSpec;

constexpr int kExitUsage = 2;
constexpr int kExitFailure = 1;
constexpr std::int64_t kVerboseIntervalNs = 1'000'000'000;

std::atomic<bool> g_stop{false};
std::atomic<bool> g_dump{false};
static_assert(std::atomic<bool>::is_always_lock_free, "signal handlers store to these flags");

extern "C" void on_stop(int) { g_stop.store(true); }
extern "C" void on_dump(int) { g_dump.store(true); }

constexpr const char* kUsage =
    "usage: servoloop-sim --bus IFACE --motor id=N[,model=M][,key=value...] [--motor ...]\n"
    "                     [--substep-us US] [--duration S] [--state-file PATH] [--verbose]\n"
    "  --bus IFACE        SocketCAN interface to answer on (e.g. vcan0)\n"
    "  --motor SPEC       one simulated drive; keys: %s\n"
    "  --substep-us US    integration sub-step, integer 10..10000 microseconds (default 100)\n"
    "  --duration S       stop after S seconds (default: run until SIGINT/SIGTERM)\n"
    "  --state-file PATH  write the state JSON here at exit and on SIGUSR1\n"
    "  --verbose          one status line per motor per second on stderr\n";

struct UsageError : std::exception {
  explicit UsageError(std::string m) : message(std::move(m)) {}
  const char* what() const noexcept override { return message.c_str(); }
  std::string message;
};

struct Options {
  std::string bus;
  std::vector<MotorSpec> motors;
  std::int64_t substep_ns = 100'000;
  std::optional<double> duration_s;
  std::string state_file;
  bool verbose = false;
};

std::optional<double> parse_double(std::string_view s) {
  double v = 0.0;
  const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  if (s.empty() || ec != std::errc{} || end != s.data() + s.size() || !std::isfinite(v)) return std::nullopt;
  return v;
}

std::optional<long long> parse_int(std::string_view s) {
  long long v = 0;
  const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  if (s.empty() || ec != std::errc{} || end != s.data() + s.size()) return std::nullopt;
  return v;
}

Options parse_args(int argc, char** argv) {
  Options o;
  for (int i = 1; i < argc; ++i) {
    std::string_view arg = argv[i];
    std::string_view value;
    bool has_value = false;
    if (const auto eq = arg.find('='); arg.starts_with("--") && eq != std::string_view::npos) {
      value = arg.substr(eq + 1);
      arg = arg.substr(0, eq);
      has_value = true;
    }
    const auto take = [&]() -> std::string_view {
      if (has_value) return value;
      if (i + 1 >= argc) throw UsageError(std::string(arg) + ": missing value");
      return argv[++i];
    };
    if (arg == "--help" || arg == "-h") {
      std::printf(kUsage, std::string(servoloop::sim::motor_spec_keys()).c_str());
      std::exit(0);
    } else if (arg == "--bus") {
      o.bus = std::string(take());
      if (o.bus.empty()) throw UsageError("--bus: empty interface name (accepted: e.g. vcan0)");
    } else if (arg == "--motor") {
      try {
        o.motors.push_back(servoloop::sim::parse_motor_spec(take()));
      } catch (const servoloop::ConfigError& e) {
        throw UsageError(e.what());
      }
    } else if (arg == "--substep-us") {
      const auto v = take();
      const auto us = parse_int(v);
      if (!us || *us < 10 || *us > 10'000) {
        throw UsageError("--substep-us: '" + std::string(v) + "' is invalid (accepted: integer 10..10000 microseconds)");
      }
      o.substep_ns = *us * 1000;
    } else if (arg == "--duration") {
      const auto v = take();
      const auto s = parse_double(v);
      if (!s || *s <= 0.0) throw UsageError("--duration: '" + std::string(v) + "' is invalid (accepted: seconds > 0)");
      o.duration_s = *s;
    } else if (arg == "--state-file") {
      o.state_file = std::string(take());
      if (o.state_file.empty()) throw UsageError("--state-file: empty path");
    } else if (arg == "--verbose" && !has_value) {
      o.verbose = true;
    } else {
      throw UsageError("unknown option '" + std::string(argv[i]) +
                       "' (accepted: --bus, --motor, --substep-us, --duration, --state-file, --verbose, --help)");
    }
  }
  if (o.bus.empty()) throw UsageError("--bus is required (accepted: a SocketCAN interface, e.g. vcan0)");
  if (o.motors.empty()) throw UsageError("at least one --motor id=N[,model=M,...] is required");
  for (std::size_t a = 0; a < o.motors.size(); ++a) {
    for (std::size_t b = a + 1; b < o.motors.size(); ++b) {
      if (o.motors[a].drive.node_id == o.motors[b].drive.node_id) {
        throw UsageError("--motor: id " + std::to_string(o.motors[a].drive.node_id) + " given twice");
      }
    }
  }
  return o;
}

void install_signals() {
  struct sigaction sa{};
  sigemptyset(&sa.sa_mask);
  sa.sa_flags = 0;  // no SA_RESTART: a signal ends the poll() at once
  sa.sa_handler = on_stop;
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
  sa.sa_handler = on_dump;
  sigaction(SIGUSR1, &sa, nullptr);
}

/// Write atomically (temp file + rename) so a reader never sees half a file.
void write_state_file(const std::string& path, const std::string& json) {
  if (path.empty()) return;
  const std::string tmp = path + ".tmp";
  {
    std::ofstream out(tmp, std::ios::trunc);
    out << json << '\n';
    if (!out) {
      std::fprintf(stderr, "servoloop-sim: cannot write state file %s: %s\n", tmp.c_str(), std::strerror(errno));
      return;
    }
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    std::fprintf(stderr, "servoloop-sim: cannot rename %s to %s: %s\n", tmp.c_str(), path.c_str(), std::strerror(errno));
  }
}

void print_status(const servoloop::sim::SimRunner& runner) {
  for (std::size_t i = 0; i < runner.drive_count(); ++i) {
    const auto& d = runner.drive(i);
    const auto& c = d.counters();
    std::fprintf(stderr,
                 "servoloop-sim: t=%.3f s motor %u %s%s p=%.4f rad v=%.4f rad/s tau=%.3f N m "
                 "rx=%llu tx=%llu malformed=%llu timeouts=%llu\n",
                 static_cast<double>(runner.sim_time_ns()) * 1e-9, d.params().node_id,
                 d.enabled() ? "enabled" : "disabled", d.timed_out() ? " (timed out)" : "", d.position_rad(),
                 d.velocity_rad_s(), d.torque_nm(), static_cast<unsigned long long>(c.rx_frames),
                 static_cast<unsigned long long>(c.tx_frames), static_cast<unsigned long long>(c.malformed),
                 static_cast<unsigned long long>(c.timeouts));
  }
}

int run(const Options& o) {
  servoloop::can::SocketCanOptions bus_options;
  for (const auto& m : o.motors) bus_options.filters.push_back({m.drive.node_id, servoloop::can::kMaxStandardId, false});
  servoloop::can::SocketCanBus bus(o.bus, bus_options);

  servoloop::sim::SimRunnerParams timing;
  timing.substep_ns = o.substep_ns;
  servoloop::sim::SimRunner runner(bus, timing);
  for (const auto& m : o.motors) runner.add_drive(m.drive, m.motor, m.position_rad);

  install_signals();
  std::printf("servoloop-sim: ready on %s (motors: %zu)\n", o.bus.c_str(), o.motors.size());
  std::fflush(stdout);

  const std::int64_t start = servoloop::monotonic_ns();
  const std::int64_t end = o.duration_s ? start + static_cast<std::int64_t>(*o.duration_s * 1e9) : -1;
  while (!g_stop.load()) {
    const std::int64_t now = servoloop::monotonic_ns();
    if (end >= 0 && now >= end) break;
    std::int64_t slice = end >= 0 ? end - now : -1;
    if (o.verbose && (slice < 0 || slice > kVerboseIntervalNs)) slice = kVerboseIntervalNs;
    runner.run(g_stop, slice, &g_dump);
    if (g_dump.exchange(false)) write_state_file(o.state_file, servoloop::sim::state_json(runner, o.motors, "signal"));
    if (o.verbose) print_status(runner);
  }

  const std::string json = servoloop::sim::state_json(runner, o.motors, "exit");
  write_state_file(o.state_file, json);
  std::printf("%s\n", json.c_str());
  std::fflush(stdout);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  Options options;
  try {
    options = parse_args(argc, argv);
  } catch (const UsageError& e) {
    std::fprintf(stderr, "servoloop-sim: %s\n(see servoloop-sim --help)\n", e.what());
    return kExitUsage;
  }
  try {
    return run(options);
  } catch (const servoloop::Error& e) {
    std::fprintf(stderr, "servoloop-sim: %s\n", e.what());
    return kExitFailure;
  }
}
