// servoloop-sim: simulated drives (MIT mode, and every protocol make_simulated_drive knows)
// answering on one or more SocketCAN interfaces (usually vcan), one thread per interface.
//
//   servoloop-sim --bus vcan0 --motor [protocol=P,][bus=IFACE,]id=1[,key=value...] [--motor ...]
//                 [--substep-us 100] [--duration S] [--state-file PATH] [--verbose]
//
// Prints "servoloop-sim: ready on IFACE[,IFACE...] (motors: N)" once it answers, and on exit (SIGINT,
// SIGTERM, --duration) one JSON line with every motor's final state and counters. SIGUSR1 writes
// the same JSON to --state-file without stopping. Bad options: a message naming the option and
// what is accepted, exit status 2. See docs/simulator.md.
#include <signal.h>

#include <pthread.h>

#include <atomic>
#include <cerrno>
#include <charconv>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <exception>
#include <fstream>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <string_view>
#include <thread>
#include <utility>
#include <vector>

#include "servoloop/can/socketcan_bus.hpp"
#include "servoloop/core/error.hpp"
#include "servoloop/core/time.hpp"
#include "servoloop/sim/sim_config.hpp"
#include "servoloop/sim/sim_runner.hpp"

namespace {

using servoloop::sim::BusReport;
using servoloop::sim::MotorSpec;

constexpr int kExitUsage = 2;
constexpr int kExitFailure = 1;
constexpr std::int64_t kVerboseIntervalNs = 1'000'000'000;
constexpr std::int64_t kSliceNs = 100'000'000;       // a runner thread looks up at least this often
constexpr auto kReportTimeout = std::chrono::seconds(2);

std::atomic<bool> g_stop{false};
std::atomic<bool> g_dump{false};
static_assert(std::atomic<bool>::is_always_lock_free, "signal handlers store to these flags");

extern "C" void on_stop(int) { g_stop.store(true); }
extern "C" void on_dump(int) { g_dump.store(true); }

constexpr const char* kUsage =
    "usage: servoloop-sim --bus IFACE --motor [protocol=P,][bus=IFACE,]id=N[,key=value...] [--motor ...]\n"
    "                     [--substep-us US] [--duration S] [--state-file PATH] [--verbose]\n"
    "  --bus IFACE        SocketCAN interface a motor answers on unless its spec says bus= (e.g. vcan0)\n"
    "  --motor SPEC       one simulated drive; keys of every protocol: %s\n"
    "                     and each protocol's own (protocol=mit when not given):\n%s"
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
      std::string protocols;
      std::string keys = servoloop::sim::protocol_keys();
      for (std::size_t start = 0; start < keys.size();) {
        const std::size_t end = keys.find('\n', start);
        protocols += "                       " + keys.substr(start, end - start + 1);
        start = end == std::string::npos ? keys.size() : end + 1;
      }
      std::printf(kUsage, std::string(servoloop::sim::motor_spec_keys()).c_str(), protocols.c_str());
      std::exit(0);
    } else if (arg == "--bus") {
      o.bus = std::string(take());
      if (o.bus.empty()) throw UsageError("--bus: empty interface name (accepted: e.g. vcan0)");
    } else if (arg == "--motor") {
      try {
        o.motors.push_back(servoloop::sim::parse_motor_spec(take()));
        servoloop::sim::make_simulated_drive(o.motors.back());  // reject bad protocol keys now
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
  if (o.motors.empty()) throw UsageError("at least one --motor id=N[,model=M,...] is required");
  for (auto& m : o.motors) {
    if (m.bus.empty()) m.bus = o.bus;
    if (m.bus.empty()) {
      throw UsageError("--motor '" + m.text + "': no bus (accepted: --bus IFACE, or bus=IFACE in the spec)");
    }
  }
  for (std::size_t a = 0; a < o.motors.size(); ++a) {
    for (std::size_t b = a + 1; b < o.motors.size(); ++b) {
      const MotorSpec& x = o.motors[a];
      const MotorSpec& y = o.motors[b];
      if (x.bus == y.bus && x.protocol == y.protocol && x.node_id == y.node_id) {
        throw UsageError("--motor: " + x.protocol + " id " + std::to_string(x.node_id) + " given twice on " + x.bus);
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

void print_status(const servoloop::sim::SimRunner& runner, std::string_view bus) {
  for (std::size_t i = 0; i < runner.drive_count(); ++i) {
    const auto& d = runner.drive(i);
    std::fprintf(stderr, "servoloop-sim: t=%.3f s %.*s %.*s %u %s%s p=%.4f rad v=%.4f rad/s tau=%.3f N m %s\n",
                 static_cast<double>(runner.sim_time_ns()) * 1e-9, static_cast<int>(bus.size()), bus.data(),
                 static_cast<int>(d.protocol().size()), d.protocol().data(), d.node_id(),
                 d.enabled() ? "enabled" : "disabled", d.timed_out() ? " (timed out)" : "", d.position_rad(),
                 d.velocity_rad_s(), d.torque_nm(), d.counters_json().c_str());
  }
}

/// One interface: its socket, its runner and the thread that serves it. Reports are made by
/// that thread (the only one touching the drives) and handed to the main thread under a mutex.
struct BusRunner {
  std::string iface;
  std::vector<MotorSpec> specs;
  std::unique_ptr<servoloop::can::SocketCanBus> bus;
  std::unique_ptr<servoloop::sim::SimRunner> runner;
  std::atomic<bool> wake{false};
  std::mutex mutex;
  std::condition_variable reported;
  BusReport report;
  std::uint64_t report_seq = 0;
  std::thread thread;

  void publish() {
    BusReport r = servoloop::sim::bus_report(*runner, specs, iface);
    const std::lock_guard lock(mutex);
    report = std::move(r);
    ++report_seq;
    reported.notify_all();
  }

  void serve(bool verbose) {
    std::int64_t next_status = servoloop::monotonic_ns() + kVerboseIntervalNs;
    while (!g_stop.load()) {
      runner->run(g_stop, kSliceNs, &wake);
      if (wake.exchange(false)) publish();
      if (verbose && servoloop::monotonic_ns() >= next_status) {
        print_status(*runner, iface);
        next_status += kVerboseIntervalNs;
      }
    }
    publish();
  }

  /// Ask the thread for a fresh report and wait for it (the last one if the thread is stuck).
  BusReport fresh_report() {
    std::unique_lock lock(mutex);
    const std::uint64_t seq = report_seq;
    wake.store(true);
    reported.wait_for(lock, kReportTimeout, [&] { return report_seq != seq; });
    return report;
  }
};

std::vector<std::unique_ptr<BusRunner>> open_runners(const Options& o) {
  std::vector<std::unique_ptr<BusRunner>> runners;
  servoloop::sim::SimRunnerParams timing;
  timing.substep_ns = o.substep_ns;
  for (const auto& m : o.motors) {
    BusRunner* r = nullptr;
    for (auto& existing : runners) {
      if (existing->iface == m.bus) r = existing.get();
    }
    if (!r) {
      runners.push_back(std::make_unique<BusRunner>());
      r = runners.back().get();
      r->iface = m.bus;
      // No kernel filters: protocols use many ids (SYNC, NMT, PDOs, node<<5|cmd); every frame
      // is offered to every drive and the rest are counted as unclaimed.
      r->bus = std::make_unique<servoloop::can::SocketCanBus>(m.bus);
      r->runner = std::make_unique<servoloop::sim::SimRunner>(*r->bus, timing);
    }
    r->specs.push_back(m);
    r->runner->add(servoloop::sim::make_simulated_drive(m));
  }
  return runners;
}

std::string state_of(std::vector<std::unique_ptr<BusRunner>>& runners, std::string_view event, bool joined) {
  std::vector<BusReport> reports;
  for (auto& r : runners) {
    if (joined) {
      reports.push_back(r->report);
    } else {
      reports.push_back(r->fresh_report());
    }
  }
  return servoloop::sim::state_json(reports, event);
}

/// Start one thread per runner with the stop/dump signals blocked, so only the main thread
/// takes them.
void start_threads(std::vector<std::unique_ptr<BusRunner>>& runners, bool verbose) {
  sigset_t block, old;
  sigemptyset(&block);
  sigaddset(&block, SIGINT);
  sigaddset(&block, SIGTERM);
  sigaddset(&block, SIGUSR1);
  pthread_sigmask(SIG_BLOCK, &block, &old);
  for (auto& r : runners) r->thread = std::thread([&r, verbose] { r->serve(verbose); });
  pthread_sigmask(SIG_SETMASK, &old, nullptr);
}

int run(const Options& o) {
  auto runners = open_runners(o);
  install_signals();
  std::string names;
  for (const auto& r : runners) names += (names.empty() ? "" : ",") + r->iface;
  start_threads(runners, o.verbose);
  std::printf("servoloop-sim: ready on %s (motors: %zu)\n", names.c_str(), o.motors.size());
  std::fflush(stdout);

  const std::int64_t start = servoloop::monotonic_ns();
  const std::int64_t end = o.duration_s ? start + static_cast<std::int64_t>(*o.duration_s * 1e9) : -1;
  while (!g_stop.load()) {
    if (end >= 0 && servoloop::monotonic_ns() >= end) break;
    if (g_dump.exchange(false)) write_state_file(o.state_file, state_of(runners, "signal", false));
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  g_stop.store(true);
  for (auto& r : runners) r->thread.join();

  const std::string json = state_of(runners, "exit", true);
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
