// servoloopd: the control daemon. Loads a TOML config, brings the drives up, runs the control
// loop on a real-time thread, serves the local control socket, and on SIGINT, SIGTERM, SIGHUP or
// SIGQUIT (or a "stop" request) disables every drive before it exits: the control thread itself
// runs the stop sequence from its next cycle (docs/safety.md).
#include <signal.h>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <iostream>
#include <memory>
#include <sstream>
#include <string>
#include <thread>

#include "servoloop/core/error.hpp"
#include "servoloop/core/parse_number.hpp"
#include "servoloop/core/time.hpp"
#include "servoloop/daemon/bus_plan.hpp"
#include "servoloop/daemon/config.hpp"
#include "servoloop/daemon/control_server.hpp"
#include "servoloop/daemon/instance_lock.hpp"
#include "servoloop/daemon/runtime.hpp"
#include "servoloop/daemon/sd_notify.hpp"
#include "servoloop/daemon/simulation.hpp"
#include "servoloop/daemon/telemetry_writer.hpp"

namespace {

constexpr const char* kUsage =
    "usage: servoloopd --config FILE [--socket PATH] [--csv PATH] [--enable-timeout-ms MS] [--check] [--simulate]\n"
    "       servoloopd --help | --version\n"
    "  --config FILE          TOML configuration (see docs/config.md)\n"
    "  --socket PATH          control socket (overrides [socket].path)\n"
    "  --csv PATH             telemetry CSV (overrides [telemetry].csv)\n"
    "  --enable-timeout-ms MS how long to wait for every drive's first reply (default 2000)\n"
    "  --check                validate the config and exit (0 = valid, 2 = invalid)\n"
    "  --simulate             serve every drive in-process by the simulator (no CAN interface is\n"
    "                         opened; the buses' bit rates are simulated); see docs/daemon.md\n"
    "exit status: 0 stopped cleanly, 2 usage or invalid config, 3 a bus, drive or socket failed,\n"
    "             4 the control thread stalled (drives disabled from the socket thread); docs/cli.md\n";

struct Args {
  std::string config, socket, csv;
  long enable_timeout_ms = 2000;
  bool check = false;
  bool simulate = false;
};

[[noreturn]] void usage_error(const std::string& msg) {
  std::cerr << "servoloopd: " << msg << "\n" << kUsage;
  std::exit(2);
}

Args parse_args(int argc, char** argv) {
  Args a;
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    auto value = [&]() -> std::string {
      if (i + 1 >= argc) usage_error("option " + arg + " needs a value");
      return argv[++i];
    };
    if (arg == "--config") a.config = value();
    else if (arg == "--socket") a.socket = value();
    else if (arg == "--csv") a.csv = value();
    else if (arg == "--enable-timeout-ms") {
      const std::string v = value();
      const auto ms = servoloop::parse_integer(v);
      if (!ms || *ms <= 0) usage_error("--enable-timeout-ms needs a positive integer, got '" + v + "'");
      a.enable_timeout_ms = *ms;
    } else if (arg == "--check") a.check = true;
    else if (arg == "--simulate") a.simulate = true;
    else if (arg == "--help" || arg == "-h") {
      std::cout << kUsage;
      std::exit(0);
    } else if (arg == "--version") {
      std::cout << "servoloopd " << SERVOLOOP_VERSION << "\n";
      std::exit(0);
    } else usage_error("unknown option '" + arg + "'");
  }
  if (a.config.empty()) usage_error("--config FILE is required");
  return a;
}

}  // namespace

int main(int argc, char** argv) {
  using namespace servoloop;
  const Args args = parse_args(argc, argv);

  // Block the stop signals in every thread; one thread waits for them synchronously.
  sigset_t stop_signals;
  sigemptyset(&stop_signals);
  // SIGHUP is what a closed SSH session sends, SIGQUIT what Ctrl-\ sends: both stop like SIGTERM.
  for (const int sig : {SIGINT, SIGTERM, SIGHUP, SIGQUIT}) sigaddset(&stop_signals, sig);
  pthread_sigmask(SIG_BLOCK, &stop_signals, nullptr);
  signal(SIGPIPE, SIG_IGN);  // a client that hangs up must not kill the daemon

  daemon::Config config;
  try {
    config = daemon::load_config_file(args.config);
  } catch (const ConfigError& e) {
    std::cerr << "servoloopd: invalid configuration\n" << e.what() << "\n";
    return 2;
  }
  // Legal settings that weaken a safety check are said at every start, not only by --check.
  for (const std::string& w : config.warnings) std::cerr << "servoloopd: warning: " << w << "\n";
  if (args.check) {
    std::cout << "servoloopd: " << args.config << " is valid (" << config.joints.size() << " joints)\n";
    std::vector<daemon::BusPlan> plans;
    for (const daemon::BusConfig& b : config.buses) plans.push_back(daemon::plan_bus(config, b));
    std::cout << daemon::bus_plan_table(plans, config.loop.rate_hz);
    return 0;
  }
  if (!args.socket.empty()) config.socket.path = args.socket;
  if (!args.csv.empty()) config.telemetry.csv = args.csv;
  // Under systemd (Type=notify, share/systemd/servoloopd.service); without NOTIFY_SOCKET a no-op.
  daemon::SdNotify notify;

  // The control thread reads `stop` every cycle (Runtime::start), so a signal reaches the drives
  // without the socket thread's poll or its clients on the path.
  std::atomic<bool> stop{false};
  std::thread([&stop, stop_signals] {
    int sig = 0;
    sigwait(&stop_signals, &sig);
    stop.store(true);
  }).detach();

  try {
    // Before any bus is opened: a second daemon on this socket or on one of these interfaces
    // exits here, naming the PID of the first, which keeps its drives and its socket.
    const daemon::InstanceLock instance(config, !args.simulate);
    // Simulated drives outlive the Runtime: ~Runtime's disable frames still reach them.
    std::unique_ptr<daemon::Simulation> simulation;
    if (args.simulate) {
      simulation = std::make_unique<daemon::Simulation>(config);
      simulation->start();
      std::cout << "servoloopd: simulating " << config.joints.size()
                << " drive(s) in-process; no CAN interface is opened" << std::endl;
    }
    // From enable() on, every way out of this block (return, exception) disables the drives
    // (~Runtime).
    daemon::Runtime runtime(config, simulation ? simulation->bus_factory() : daemon::BusFactory{});
    // Before the enable: a bus whose bit rate the daemon could not read back is said at every start.
    for (const std::string& line : runtime.bus_checks()) std::cout << "servoloopd: note: " << line << "\n";
    std::vector<std::string> names;
    for (const auto& j : config.joints) names.push_back(j.name);
    std::vector<std::string> bus_names;
    for (const auto& b : config.buses) bus_names.push_back(b.name);
    // After the instance lock: a second daemon on this config must not rename the first's CSV.
    daemon::TelemetryWriter telemetry(config.telemetry.csv, names, bus_names);
    runtime.enable(std::chrono::milliseconds(args.enable_timeout_ms));
    for (const std::string& line : runtime.drive_checks()) std::cout << "servoloopd: " << line << "\n";
    // A fatal signal or std::terminate from here on sends these frames before the process dies.
    const daemon::CrashGuard crash_guard(runtime.emergency_frames());
    daemon::ControlServer server(runtime, daemon::server_params(config.socket));
    server.report_telemetry(&telemetry);
    rt::LoopState last_state = rt::LoopState::kStarting;
    server.on_tick([&] {
      // The state before the drain: the loop pushes a cycle's record before its status, so the
      // rows up to the fault are in the ring by then and reach the disk with the sync.
      const rt::LoopState state = runtime.loop().status().load().last.state;
      telemetry.drain(runtime.loop().telemetry());
      if (state == rt::LoopState::kFault && last_state != rt::LoopState::kFault) telemetry.sync();
      last_state = state;
      runtime.service_buses(servoloop::monotonic_ns());
      if (runtime.check_liveness(servoloop::monotonic_ns())) {
        // The control thread stopped cycling: the drives have just been sent their disable
        // frames from this thread. Joining a thread that may never come back would hang.
        telemetry.drain(runtime.loop().telemetry());
        telemetry.sync();
        std::cerr << "servoloopd: the control thread has not cycled for " << config.loop.stall_ms
                  << " ms: drives disabled from the socket thread; exiting" << std::endl;
        notify.status("stalled: the control thread has not cycled for " + std::to_string(config.loop.stall_ms) +
                      " ms; drives disabled from the socket thread; exiting 4");
        std::_Exit(4);
      }
      // Reached only while the control thread cycles (check_liveness latches a stall): systemd's
      // watchdog then stands for the control thread's liveness, not just this thread's.
      notify.watchdog(servoloop::monotonic_ns());
    });
    runtime.start(&stop);
    std::ostringstream running;
    running << "running " << config.joints.size() << " joint(s) at " << config.loop.rate_hz << " Hz; socket "
            << config.socket.path.string();
    std::cout << "servoloopd: " << running.str() << std::endl;
    for (const auto& note : runtime.realtime().notes) std::cout << "servoloopd: note: " << note << std::endl;
    // The drives are enabled and the control thread runs: only now is the unit started.
    notify.ready(running.str());
    server.serve(stop);
    notify.stopping();
    runtime.stop();
    telemetry.drain(runtime.loop().telemetry());
    telemetry.sync();
    const std::string status = server.handle_request(R"({"cmd":"status"})");
    const daemon::TelemetryFileCounters& tc = telemetry.counters();
    std::cout << "servoloopd: stopped; drives disabled; telemetry records " << tc.records << ", rows written "
              << tc.rows_written << ", rows lost " << tc.rows_lost << ", write errors " << tc.write_errors
              << (tc.last_error.empty() ? "" : " (last: " + tc.last_error + ")") << "\n"
              << status << std::endl;
    if (simulation) {
      // The stop sequence has gone out; let the wire carry it, then report what the drives did.
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
      simulation->stop();
      std::cout << "servoloopd: simulation: " << simulation->state_json("exit") << std::endl;
    }
  } catch (const Error& e) {
    std::cerr << "servoloopd: " << e.what() << std::endl;
    return 3;
  }
  return 0;
}
