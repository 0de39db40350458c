// servoloop-sim: simulated drives (MIT mode, and every protocol make_simulated_drive knows)
// answering on one or more SocketCAN interfaces (usually vcan), one thread per interface.
//
//   servoloop-sim --bus vcan0 --motor [protocol=P,][bus=IFACE,]id=1[,key=value...] [--motor ...]
//                 [--robot urdf=FILE,ids=1:2[,bus=IFACE][,gravity=X:Y:Z][,viscous=B][,model=M][,position=Q:Q]]
//                 [--wire [bus=IFACE,]bitrate=N[,data_bitrate=N][,txqueuelen=N]]
//                 [--substep-us 100] [--duration S] [--state-file PATH] [--verbose]
//
// Prints "servoloop-sim: ready on IFACE[,IFACE...] (motors: N)" once it answers, and on exit (SIGINT,
// SIGTERM, --duration) one JSON line with every motor's final state and counters. SIGUSR1 writes
// the same JSON to --state-file without stopping. Bad options: a message naming the option and
// what is accepted, exit status 2. See docs/simulator.md.
#include <signal.h>

#include <pthread.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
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
#include "servoloop/core/parse_number.hpp"
#include "servoloop/core/time.hpp"
#include "servoloop/drivers/mit_codec.hpp"
#include "servoloop/dynamics/model.hpp"
#include "servoloop/sim/mit_spec.hpp"
#include "servoloop/sim/robot_plant.hpp"
#include "servoloop/sim/sim_config.hpp"
#include "servoloop/sim/sim_runner.hpp"

namespace {

using servoloop::parse_double;
using servoloop::parse_integer;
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
    "                     [--robot urdf=FILE,ids=N:N...[,bus=IFACE][,gravity=X:Y:Z][,viscous=B][,model=M]\n"
    "                              [,position=Q:Q...]]\n"
    "                     [--wire [bus=IFACE,]bitrate=N[,data_bitrate=N][,txqueuelen=N]]\n"
    "                     [--substep-us US] [--duration S] [--state-file PATH] [--verbose]\n"
    "       servoloop-sim --help | --version\n"
    "  --bus IFACE        SocketCAN interface a motor answers on unless its spec says bus= (e.g. vcan0)\n"
    "  --motor SPEC       one simulated drive; keys of every protocol: %s\n"
    "                     and each protocol's own (protocol=mit when not given):\n%s"
    "  --robot SPEC       a URDF robot integrated as one rigid-body plant (ABA) whose moving joints\n"
    "                     are MIT drives with ids= in the URDF's joint order; gravity [m/s^2] default\n"
    "                     0:0:-9.81, viscous friction b [N m s/rad] per joint default 0, model default AK80-6,\n"
    "                     position [rad] per joint where it starts at rest, default 0 each\n"
    "  --wire SPEC        carry the bus's frames one at a time at its bit rate, lowest id first, the\n"
    "                     drives answering latency= us after a frame (default per protocol), instead\n"
    "                     of at once; bus default --bus, data_bitrate default bitrate [bit/s],\n"
    "                     txqueuelen the host's transmit queue [frames] (default 10)\n"
    "  --substep-us US    integration sub-step, integer 10..10000 microseconds (default 100)\n"
    "  --duration S       stop after S seconds (default: run until SIGINT/SIGTERM)\n"
    "  --state-file PATH  write the state JSON here at exit and on SIGUSR1\n"
    "  --verbose          one status line per motor per second on stderr\n"
    "exit status: 0 stopped (signal or --duration), 1 an interface or file failed, 2 usage; docs/cli.md\n";

struct UsageError : std::exception {
  explicit UsageError(std::string m) : message(std::move(m)) {}
  const char* what() const noexcept override { return message.c_str(); }
  std::string message;
};

/// One --robot: the model and the MIT drive spec of each of its joints (coordinate order).
struct RobotSpec {
  std::string text;
  servoloop::dynamics::Model model;
  double viscous = 0.0;                 // [N m s/rad]
  std::vector<MotorSpec> joints;
  Eigen::VectorXd position{};           // [rad] where it is at rest at start; empty = zeros
};

struct Options {
  std::string bus;
  std::vector<MotorSpec> motors;
  std::vector<RobotSpec> robots;
  std::vector<servoloop::sim::WireSpec> wires;
  std::int64_t substep_ns = 100'000;
  std::optional<double> duration_s;
  std::string state_file;
  bool verbose = false;
};

constexpr std::string_view kRobotKeys = "urdf, ids, bus, gravity, viscous, model, position";

/// "a:b:c" as numbers; nullopt when any part is not a finite number.
std::optional<std::vector<double>> parse_list(std::string_view s) {
  std::vector<double> out;
  for (std::size_t start = 0;;) {
    const std::size_t end = std::min(s.find(':', start), s.size());
    const auto v = parse_double(s.substr(start, end - start));
    if (!v) return std::nullopt;
    out.push_back(*v);
    if (end == s.size()) return out;
    start = end + 1;
  }
}

RobotSpec parse_robot_spec(std::string_view text) {
  const std::string who = "--robot '" + std::string(text) + "'";
  const auto bad = [&](std::string_view key, std::string_view value, std::string_view accepted) {
    return UsageError(who + ": " + std::string(key) + "='" + std::string(value) + "' is invalid (accepted: " +
                      std::string(accepted) + ")");
  };
  std::string urdf, bus, model = std::string(servoloop::sim::kDefaultSimMitModel);
  std::vector<double> ids, gravity{0.0, 0.0, -9.81}, position;
  double viscous = 0.0;
  for (std::size_t start = 0; start <= text.size();) {
    const std::size_t end = std::min(text.find(',', start), text.size());
    const std::string_view item = text.substr(start, end - start);
    start = end + 1;
    const std::size_t eq = item.find('=');
    if (eq == std::string_view::npos) throw UsageError(who + ": '" + std::string(item) + "' is not key=value (keys: " + std::string(kRobotKeys) + ")");
    const std::string_view key = item.substr(0, eq), value = item.substr(eq + 1);
    if (key == "urdf") {
      urdf = std::string(value);
    } else if (key == "bus") {
      bus = std::string(value);
    } else if (key == "model") {
      model = std::string(value);
    } else if (key == "ids") {
      const auto v = parse_list(value);
      if (!v) throw bad(key, value, "node ids separated by ':', e.g. 1:2");
      ids = *v;
    } else if (key == "gravity") {
      const auto v = parse_list(value);
      if (!v || v->size() != 3) throw bad(key, value, "X:Y:Z [m/s^2], e.g. 0:0:-9.81");
      gravity = *v;
    } else if (key == "position") {
      const auto v = parse_list(value);
      if (!v) throw bad(key, value, "joint positions [rad] separated by ':', e.g. -1.5708:0");
      position = *v;
    } else if (key == "viscous") {
      const auto v = parse_double(value);
      if (!v || *v < 0.0) throw bad(key, value, "number >= 0 [N m s/rad]");
      viscous = *v;
    } else {
      throw UsageError(who + ": unknown key '" + std::string(key) + "' (accepted: " + std::string(kRobotKeys) + ")");
    }
  }
  if (urdf.empty()) throw UsageError(who + ": urdf=FILE is required");
  try {
    RobotSpec r{std::string(text), servoloop::dynamics::Model::from_urdf_file(urdf), viscous, {}, {}};
    r.model.set_gravity({gravity[0], gravity[1], gravity[2]});
    const auto names = r.model.joint_names();
    if (!position.empty()) {
      if (position.size() != names.size()) {
        throw bad("position", std::to_string(position.size()) + " values", "one per moving joint of the URDF");
      }
      r.position = Eigen::Map<const Eigen::VectorXd>(position.data(), static_cast<Eigen::Index>(position.size()));
    }
    if (ids.size() != names.size()) {
      std::string list;
      for (const auto& n : names) list += (list.empty() ? "" : ":") + n;
      throw UsageError(who + ": ids= gives " + std::to_string(ids.size()) + " ids, the URDF has " +
                       std::to_string(names.size()) + " moving joints (" + list + ")");
    }
    for (const double id : ids) {
      MotorSpec m;
      m.text = r.text;
      m.protocol = std::string(servoloop::drivers::mit::kProtocolName);  // the robot plant serves MIT drives
      m.bus = bus;
      if (id != std::floor(id) || id < 1 || id > 255) throw bad("ids", std::to_string(id), "integers 1..255");
      m.node_id = static_cast<std::uint32_t>(id);
      m.model = model;
      servoloop::sim::make_simulated_mit_drive(m);  // reject a bad model now
      r.joints.push_back(std::move(m));
    }
    return r;
  } catch (const servoloop::ConfigError& e) {
    throw UsageError(who + ": " + e.what());
  }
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
    } else if (arg == "--version" && !has_value) {
      std::printf("servoloop-sim %s\n", SERVOLOOP_VERSION);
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
    } else if (arg == "--robot") {
      o.robots.push_back(parse_robot_spec(take()));
    } else if (arg == "--wire") {
      try {
        o.wires.push_back(servoloop::sim::parse_wire_spec(take()));
      } catch (const servoloop::ConfigError& e) {
        throw UsageError(e.what());
      }
    } else if (arg == "--substep-us") {
      const auto v = take();
      const auto us = parse_integer(v);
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
                       "' (accepted: --bus, --motor, --robot, --wire, --substep-us, --duration, --state-file, --verbose, --help, --version)");
    }
  }
  if (o.motors.empty() && o.robots.empty()) {
    throw UsageError("at least one --motor id=N[,model=M,...] or --robot urdf=FILE,ids=N:N... is required");
  }
  std::vector<MotorSpec*> all;
  for (auto& m : o.motors) all.push_back(&m);
  for (auto& r : o.robots) {
    for (auto& m : r.joints) all.push_back(&m);
  }
  for (auto* m : all) {
    if (m->bus.empty()) m->bus = o.bus;
    if (m->bus.empty()) {
      throw UsageError("'" + m->text + "': no bus (accepted: --bus IFACE, or bus=IFACE in the spec)");
    }
  }
  for (std::size_t w = 0; w < o.wires.size(); ++w) {
    auto& wire = o.wires[w];
    if (wire.bus.empty()) wire.bus = o.bus;
    const bool used = std::any_of(all.begin(), all.end(), [&](const MotorSpec* m) { return m->bus == wire.bus; });
    if (!used) throw UsageError("--wire '" + wire.text + "': no motor answers on bus '" + wire.bus + "'");
    for (std::size_t v = 0; v < w; ++v) {
      if (o.wires[v].bus == wire.bus) throw UsageError("--wire: bus '" + wire.bus + "' given twice");
    }
  }
  for (std::size_t a = 0; a < all.size(); ++a) {
    for (std::size_t b = a + 1; b < all.size(); ++b) {
      const MotorSpec& x = *all[a];
      const MotorSpec& y = *all[b];
      if (x.bus == y.bus && x.protocol == y.protocol && x.node_id == y.node_id) {
        throw UsageError("--motor/--robot: " + x.protocol + " id " + std::to_string(x.node_id) + " given twice on " + x.bus);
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

BusRunner& runner_for(std::vector<std::unique_ptr<BusRunner>>& runners, const std::string& iface,
                      const servoloop::sim::SimRunnerParams& timing) {
  for (auto& existing : runners) {
    if (existing->iface == iface) return *existing;
  }
  auto r = std::make_unique<BusRunner>();
  r->iface = iface;
  // No kernel filters: protocols use many ids (SYNC, NMT, PDOs, node<<5|cmd); every frame
  // is offered to every drive and the rest are counted as unclaimed.
  r->bus = std::make_unique<servoloop::can::SocketCanBus>(iface);
  r->runner = std::make_unique<servoloop::sim::SimRunner>(*r->bus, timing);
  runners.push_back(std::move(r));
  return *runners.back();
}

std::vector<std::unique_ptr<BusRunner>> open_runners(const Options& o) {
  std::vector<std::unique_ptr<BusRunner>> runners;
  servoloop::sim::SimRunnerParams timing;
  timing.substep_ns = o.substep_ns;
  for (const auto& m : o.motors) {
    BusRunner& r = runner_for(runners, m.bus, timing);
    r.specs.push_back(m);
    r.runner->add(servoloop::sim::make_simulated_drive(m), servoloop::sim::reply_latency_ns(m));
  }
  for (const auto& robot : o.robots) {
    // One plant per robot, on the runner of its (single) bus, so one thread integrates it.
    BusRunner& r = runner_for(runners, robot.joints.front().bus, timing);
    auto& plant = r.runner->add_plant(
        std::make_unique<servoloop::sim::RobotPlant>(robot.model, Eigen::VectorXd::Constant(1, robot.viscous), robot.position));
    for (std::size_t j = 0; j < robot.joints.size(); ++j) {
      r.specs.push_back(robot.joints[j]);
      r.runner->add(servoloop::sim::make_simulated_mit_drive(robot.joints[j], plant, j),
                    servoloop::sim::reply_latency_ns(robot.joints[j]));
    }
  }
  for (const auto& wire : o.wires) runner_for(runners, wire.bus, timing).runner->set_wire(wire.params);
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
  std::size_t motors = o.motors.size();
  for (const auto& r : o.robots) motors += r.joints.size();
  std::printf("servoloop-sim: ready on %s (motors: %zu)\n", names.c_str(), motors);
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
