// The daemon's threads at once, as servoloopd runs them (cpp/apps/servoloopd/main.cpp): the
// control thread (Runtime::start, its simulated drives answered on that thread), the control
// server's serve() thread with a client on the socket and the daemon's on_tick work (telemetry,
// bus service, liveness), and a signal thread that sigwaits on a blocked SIGTERM and sets the
// stop flag the other two read. TSan and ASan run it (tools/run-tests.sh).
#include <gtest/gtest.h>
#include <pthread.h>
#include <signal.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>
#include <vector>

#include "servoloop/core/time.hpp"
#include "servoloop/daemon/control_server.hpp"
#include "servoloop/drivers/cia402_codec.hpp"
#include "served_daemon.hpp"
#include "sim_rig.hpp"

namespace {

using namespace servoloop;
using nlohmann::json;
namespace wire = test::wire;

// 250 Hz: a sanitized control thread that also runs the simulated drives keeps its period on two
// shared cores; missed deadlines are counted, not faulted (overruns are not what is tested here),
// and a stall is what a descheduled process would never see under 1 s.
constexpr std::string_view kThreadedLoop = "rate_hz = 250\nfeedback_timeout_ms = 200\noverrun_limit = 0\nstall_ms = 1000\n";

// The stop sequence's frames at the end of the buses' logs: loop.stop_cycles (3) cycles of every
// drive's disable frames, nothing after. can1's daemon heartbeat (0x77F) is set aside.
void expect_stop_sequence_last(const test::SimBus& can0, const test::SimBus& can1) {
  const auto mit = can0.sent();
  std::vector<can::Frame> cia;
  for (const can::Frame& f : can1.sent()) {
    if (f.id != 0x77F) cia.push_back(f);
  }
  ASSERT_GE(mit.size(), 12u);
  ASSERT_GE(cia.size(), 6u);
  EXPECT_EQ(can0.log_dropped(), 0u);
  EXPECT_EQ(can1.log_dropped(), 0u);
  for (std::size_t k = 0; k < 3; ++k) {
    SCOPED_TRACE(k);
    const std::size_t m = mit.size() - 4 * (k + 1), c = cia.size() - 2 * (k + 1);
    for (const std::uint32_t node : {1u, 2u}) {
      EXPECT_TRUE(wire::is_mit_zero_command(mit[m + 2 * (node - 1)], node, "AK80-6"));
      EXPECT_TRUE(wire::is_mit_special(mit[m + 2 * (node - 1) + 1], node, drivers::mit::MitSpecial::kExitMotorMode));
    }
    const bool down = wire::is_cia402_rpdo1(cia[c], 5, drivers::cia402::cw::kSwitchOn) ||
                      wire::is_cia402_rpdo1(cia[c], 5, drivers::cia402::cw::kShutdown) ||
                      wire::is_cia402_rpdo1(cia[c], 5, drivers::cia402::cw::kDisableVoltage);
    EXPECT_TRUE(down);
    EXPECT_TRUE(wire::is_sync(cia[c + 1]));
  }
  // A joint at rest before the others gets its disable frames from then on, so each cycle until
  // all of them are (the three counted ones): from its first exit frame, nothing else.
  for (const std::uint32_t node : {1u, 2u}) {
    SCOPED_TRACE(node);
    std::size_t exits = 0;
    for (const can::Frame& f : mit) {
      if (f.id != node) continue;
      const bool exit = wire::is_mit_special(f, node, drivers::mit::MitSpecial::kExitMotorMode);
      if (exits > 0) {
        EXPECT_TRUE(exit || wire::is_mit_zero_command(f, node, "AK80-6")) << "a command after disabling";
      }
      exits += exit;
    }
    EXPECT_GE(exits, 3u);
  }
}

// The elbow's position in a status reply [rad]; NaN when the reply is not one.
double elbow_position(const json& status) {
  if (!status.is_object() || !status.contains("joints") || status["joints"].size() < 2) return std::nan("");
  return status["joints"][1].value("position", std::nan(""));
}

TEST(DaemonThreads, ASigtermWhileAClientIsServedStopsTheControlThreadAndEveryDriveEndsDisabled) {
  // Blocked before any thread starts: every thread inherits the mask, so only sigwait takes it.
  sigset_t term, before;
  sigemptyset(&term);
  sigaddset(&term, SIGTERM);
  ASSERT_EQ(pthread_sigmask(SIG_BLOCK, &term, &before), 0);
  {
    test::LockstepDaemon d(test::config_text(kThreadedLoop), test::kSpecs);
    d.runtime.enable(std::chrono::milliseconds(5000));
    daemon::ServerParams params;
    params.socket_path = test::unique_socket_path();
    daemon::ControlServer server(d.runtime, params);
    std::atomic<bool> stop{false};
    std::uint64_t records = 0;  // the serving thread's, read after it is joined
    server.on_tick([&] {
      rt::TelemetryRecord r;
      while (d.runtime.loop().telemetry().pop(r)) ++records;
      d.runtime.service_buses(monotonic_ns());
      d.runtime.check_liveness(monotonic_ns());
    });
    std::thread signals([&stop, term] {
      int sig = 0;
      sigwait(&term, &sig);
      stop.store(true);
    });
    // From here until runtime.stop() the control thread owns the buses and their drives.
    test::SimBus& can0 = d.rig.bus("can0");
    test::SimBus& can1 = d.rig.bus("can1");
    can0.serve_on_receive(true);
    can1.serve_on_receive(true);
    d.runtime.start(&stop);
    std::thread serving([&] { server.serve(stop); });

    const int fd = test::connect_client(params.socket_path);
    std::string buffer;
    // The client asks for the status until it shows what is awaited (at most 30 s).
    auto status_once = [&](auto&& awaited) {
      json st;
      const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(30);
      while (!awaited(st = test::request(fd, buffer, R"({"cmd":"status"})")) && std::chrono::steady_clock::now() < deadline) {
        std::this_thread::sleep_for(std::chrono::milliseconds(10));
      }
      return st;
    };
    const auto running = [](const json& s) { return s.is_object() && s.value("state", "") == "running"; };
    EXPECT_TRUE(running(status_once(running))) << "the control thread cycles";
    EXPECT_EQ(test::request(fd, buffer, R"({"cmd":"set","joint":"elbow","position":0.4})"), json({{"ok", true}}));
    // The set reaches the drive through the control thread while the client keeps asking.
    const json st = status_once([](const json& s) { return std::fabs(elbow_position(s) - 0.4) < 0.02; });
    EXPECT_NEAR(elbow_position(st), 0.4, 0.02) << "the elbow got to its setpoint: " << st.dump();
    EXPECT_TRUE(st.is_object() && st["fault"].is_null()) << st.dump();

    ASSERT_EQ(pthread_kill(signals.native_handle(), SIGTERM), 0);
    signals.join();
    serving.join();  // serve() returns on the flag
    d.runtime.stop();  // joins the control thread, which ran its stop sequence on the flag
    ::close(fd);
    can0.serve_on_receive(false);
    can1.serve_on_receive(false);
    EXPECT_FALSE(server.stop_requested()) << "the signal stopped it, not a request";
    EXPECT_EQ(d.status().last.state, rt::LoopState::kStopped);
    EXPECT_FALSE(d.runtime.stalled());
    EXPECT_GT(records, 0u) << "the serving thread drained telemetry";
    expect_stop_sequence_last(can0, can1);
    d.rig.step(1'000'000);  // the drives run the last frames
    EXPECT_FALSE(d.rig.drive("can0", 1).enabled());
    EXPECT_FALSE(d.rig.drive("can0", 2).enabled());
    EXPECT_FALSE(d.rig.drive("can1", 5).enabled());
  }
  pthread_sigmask(SIG_SETMASK, &before, nullptr);
}

}  // namespace
