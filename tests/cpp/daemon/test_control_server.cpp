// ControlServer: every request of the control socket (status, set, reset, stop, and the bad
// ones) answered by a daemon whose loop runs in lockstep on simulated drives (sim_rig.hpp), plus
// one round trip over the Unix socket itself and the telemetry the loop publishes.
#include <gtest/gtest.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/time.h>
#include <sys/un.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>
#include <vector>

#include "servoloop/core/error.hpp"
#include "servoloop/daemon/control_server.hpp"
#include "servoloop/daemon/telemetry_writer.hpp"
#include "served_daemon.hpp"
#include "sim_rig.hpp"

namespace {

using namespace servoloop;
using nlohmann::json;
using test::config_text;
using test::connect_client;
using test::kSpecs;
using test::LockstepDaemon;
using test::read_line;
using test::request;
using test::ServedDaemon;
using test::unique_socket_path;
namespace wire = test::wire;
namespace fs = std::filesystem;

void expect_error(const json& reply, const std::string& message) {
  EXPECT_EQ(reply.at("ok"), false) << reply.dump();
  EXPECT_EQ(reply.at("error"), message) << reply.dump();
}

void expect_same_setpoint(const servoloop::Setpoint& a, const servoloop::Setpoint& b) {
  EXPECT_EQ(a.position_rad, b.position_rad);
  EXPECT_EQ(a.velocity_rad_s, b.velocity_rad_s);
  EXPECT_EQ(a.acceleration_rad_s2, b.acceleration_rad_s2);
  EXPECT_EQ(a.torque_ff_nm, b.torque_ff_nm);
}

// --- status -----------------------------------------------------------------------------------

TEST(ControlServer, StatusBeforeTheFirstCycleIsStartingWithEveryJointNamed) {
  ServedDaemon s(/*enable=*/false);
  const json st = s.status();
  EXPECT_EQ(st.at("ok"), true);
  EXPECT_EQ(st.at("state"), "starting");
  EXPECT_EQ(st.at("cycle"), 0);
  EXPECT_EQ(st.at("fault"), nullptr);
  EXPECT_EQ(st.at("telemetry"), nullptr) << "no writer reported";
  ASSERT_EQ(st.at("joints").size(), 3u);
  EXPECT_EQ(st["joints"][0]["name"], "shoulder");
  EXPECT_EQ(st["joints"][1]["name"], "elbow");
  EXPECT_EQ(st["joints"][2]["name"], "cia5");
}

TEST(ControlServer, StatusReportsTheRunningLoopItsJointsBusesAndCounters) {
  ServedDaemon s;
  const rt::LoopStatus ls = s.d.status();
  const json st = s.status();
  EXPECT_EQ(st.at("ok"), true);
  EXPECT_EQ(st.at("state"), "running");
  EXPECT_EQ(st.at("cycle"), 99) << "cycles 0..99";
  EXPECT_EQ(st.at("rate_hz"), 1000.0);
  EXPECT_EQ(st.at("fault"), nullptr);
  const double held[] = {0.1, -0.2, 0.3};
  ASSERT_EQ(st.at("joints").size(), 3u);
  for (std::size_t i = 0; i < 3; ++i) {
    const json& j = st["joints"][i];
    SCOPED_TRACE(j.dump());
    EXPECT_NEAR(j.at("setpoint").get<double>(), held[i], 1e-3) << "held where it was at enable";
    EXPECT_EQ(j.at("position").get<double>(), ls.last.joints[i].position_rad);
    EXPECT_NEAR(j.at("position").get<double>(), held[i], 5e-3);
    EXPECT_EQ(j.at("command").get<double>(), ls.last.joints[i].command_nm);
    EXPECT_EQ(j.at("feedback_age_cycles"), 0);
  }
  EXPECT_NEAR(st["joints"][1]["position"].get<double>(), s.d.rig.drive("can0", 2).position_rad(), 1e-3);
  ASSERT_EQ(st.at("buses").size(), 2u);
  EXPECT_EQ(st["buses"][0]["name"], "can0");
  EXPECT_EQ(st["buses"][1]["name"], "can1");
  EXPECT_EQ(st["buses"][0]["state"], "ok");
  EXPECT_EQ(st["buses"][0]["sync_frames"], 0);
  EXPECT_EQ(st["buses"][1]["sync_frames"], 100) << "one SYNC per cycle on the CiA 402 bus";
  EXPECT_EQ(st["buses"][0]["rx_overflow"], 0);
  EXPECT_EQ(st["buses"][0]["reopen_attempts"], 0);
  const json& c = st.at("counters");
  EXPECT_EQ(c.at("rx_frames"), ls.rx_frames);
  EXPECT_GE(c.at("rx_frames").get<std::uint64_t>(), 300u) << "a reply per joint and cycle";
  EXPECT_EQ(c.at("tx_frames"), ls.tx_frames);
  EXPECT_EQ(c.at("tx_failed"), 0);
  EXPECT_EQ(c.at("rx_malformed"), 0);
  EXPECT_EQ(st.at("timing").at("overruns"), 0);
  EXPECT_EQ(st.at("realtime").at("sched_fifo"), false) << "no control thread was started";
  EXPECT_TRUE(st.at("realtime").at("notes").empty());
  s.d.tick(50);
  EXPECT_EQ(s.status().at("cycle"), 149);
}

// --- set ------------------------------------------------------------------------------------

TEST(ControlServer, SetWithAPositionOnlyStoresZeroVelocityAndTorqueAndTheJointGetsThere) {
  ServedDaemon s;
  EXPECT_EQ(s.ask(R"({"cmd":"set","joint":"elbow","position":0.5})"), json({{"ok", true}}));
  expect_same_setpoint(s.d.setpoint(1), {0.5, 0.0, 0.0, 0.0});
  s.d.tick(2500);
  const json st = s.status();
  EXPECT_EQ(st.at("fault"), nullptr);
  EXPECT_EQ(st["joints"][1]["setpoint"], 0.5);
  EXPECT_NEAR(st["joints"][1]["position"].get<double>(), 0.5, 0.01);
  EXPECT_NEAR(s.d.rig.drive("can0", 2).position_rad(), 0.5, 0.01);
  EXPECT_NEAR(st["joints"][0]["position"].get<double>(), 0.1, 0.01) << "the other joints hold";
}

TEST(ControlServer, SetWithVelocityAndTorqueFeedforwardStoresThem) {
  ServedDaemon s;
  EXPECT_EQ(s.ask(R"({"cmd":"set","joint":"cia5","position":1,"velocity":0.5,"torque_ff":-0.25})").at("ok"), true);
  expect_same_setpoint(s.d.setpoint(2), {1.0, 0.5, 0.0, -0.25});
  EXPECT_EQ(s.ask(R"({"cmd":"set","joint":"shoulder","position":-0.5,"torque_ff":0.125})").at("ok"), true);
  expect_same_setpoint(s.d.setpoint(0), {-0.5, 0.0, 0.0, 0.125});
  EXPECT_EQ(s.ask(R"({"cmd":"set","joint":"shoulder","position":-0.5,"velocity":-2})").at("ok"), true);
  expect_same_setpoint(s.d.setpoint(0), {-0.5, -2.0, 0.0, 0.0});
}

TEST(ControlServer, SetToAnUnknownJointNamesTheJointsThereAre) {
  ServedDaemon s;
  const servoloop::Setpoint before = s.d.setpoint(0);
  expect_error(s.ask(R"({"cmd":"set","joint":"knee","position":0.1})"),
               "unknown joint 'knee' (joints: shoulder, elbow, cia5)");
  expect_error(s.ask(R"({"cmd":"set","joint":"Shoulder","position":0.1})"),
               "unknown joint 'Shoulder' (joints: shoulder, elbow, cia5)");
  expect_same_setpoint(s.d.setpoint(0), before);
}

TEST(ControlServer, SetRejectsNonFiniteAndOutOfLimitValuesAndKeepsTheSetpoint) {
  ServedDaemon s;
  const servoloop::Setpoint before = s.d.setpoint(1);
  // JSON has no NaN or infinity: such requests do not parse.
  const std::string not_json = "request is not valid JSON (expected one object per line, e.g. {\"cmd\":\"status\"})";
  expect_error(s.ask(R"({"cmd":"set","joint":"elbow","position":NaN})"), not_json);
  expect_error(s.ask(R"({"cmd":"set","joint":"elbow","position":Infinity})"), not_json);
  expect_error(s.ask(R"({"cmd":"set","joint":"elbow","position":0.1,"velocity":1e999})"), not_json);
  expect_error(s.ask(R"({"cmd":"set","joint":"elbow","position":3.5})"),
               "position 3.5 rad is outside the limits of joint 'elbow' [-3, 3]");
  expect_error(s.ask(R"({"cmd":"set","joint":"elbow","position":-3.25})"),
               "position -3.25 rad is outside the limits of joint 'elbow' [-3, 3]");
  expect_error(s.ask(R"({"cmd":"set","joint":"elbow","position":0.1,"velocity":-20.5})"),
               "velocity -20.5 rad/s exceeds the velocity_limit of joint 'elbow' (20)");
  expect_error(s.ask(R"({"cmd":"set","joint":"elbow","position":0.1,"torque_ff":3.01})"),
               "torque_ff 3.01 N m exceeds the torque_limit of joint 'elbow' (3)");
  expect_same_setpoint(s.d.setpoint(1), before);
  s.d.tick(200);
  EXPECT_NEAR(s.d.rig.drive("can0", 2).position_rad(), -0.2, 5e-3) << "still holding";
}

TEST(ControlServer, SetWithMissingOrMistypedFieldsSaysWhatItNeeds) {
  ServedDaemon s;
  const servoloop::Setpoint before = s.d.setpoint(0);
  expect_error(s.ask(R"({"cmd":"set","position":0.1})"), "'set' needs \"joint\": NAME");
  expect_error(s.ask(R"({"cmd":"set","joint":0,"position":0.1})"), "'joint' must be a string, got number 0");
  expect_error(s.ask(R"({"cmd":"set","joint":"shoulder"})"), "'set' needs \"position\": RAD");
  expect_error(s.ask(R"({"cmd":"set","joint":"shoulder","position":"0.1"})"),
               "'position' must be a number, got string \"0.1\"");
  expect_error(s.ask(R"({"cmd":"set","joint":"shoulder","position":0.1,"velocity":"fast"})"),
               "'velocity' must be a number, got string \"fast\"");
  expect_error(s.ask(R"({"cmd":"set","joint":"shoulder","position":0.1,"torque_ff":null})"),
               "'torque_ff' must be a number, got null");
  expect_error(s.ask(R"({"cmd":"set","joint":"shoulder","position":[0.1]})"),
               "'position' must be a number, got array of 1 element");
  expect_same_setpoint(s.d.setpoint(0), before);
}

// --- reset ----------------------------------------------------------------------------------

TEST(ControlServer, ResetClearsAFeedbackTimeoutOnlyOnceTheDriveAnswersAgain) {
  ServedDaemon s;
  s.d.rig.bus("can1").set_silent(true);  // the CiA 402 drive stops answering
  s.d.tick(25);                           // > feedback_timeout_ms (20 cycles at 1 kHz)
  json st = s.status();
  ASSERT_NE(st.at("fault"), nullptr) << st.dump();
  EXPECT_EQ(st.at("state"), "fault");
  EXPECT_EQ(st["fault"]["reason"], "feedback_timeout");
  EXPECT_EQ(st["fault"]["joint"], "cia5");
  EXPECT_EQ(st["fault"]["bus"], nullptr);
  EXPECT_EQ(st["fault"]["value"], 20.0);
  EXPECT_EQ(st["joints"][2]["command"], 0.0) << "zero torque while faulted";
  // The reset's wait steps the lockstep loop (servoloopd's sleeps and drains telemetry).
  s.server.on_wait_round([&] { s.d.tick(); });
  // Still silent: the loop tries for reset_timeout_ms, then the reply says which drive and why.
  const json reply = s.ask(R"({"cmd":"reset"})");
  ASSERT_EQ(reply.at("ok"), false) << reply.dump();
  EXPECT_NE(reply.at("error").get<std::string>().find("reset failed: cia5 (cia402 node 5): "), std::string::npos)
      << reply.dump();
  EXPECT_EQ(s.status()["fault"]["reason"], "feedback_timeout");
  EXPECT_EQ(s.status()["recovery_failures"], 1);
  // Answering again, the next reset clears it.
  s.d.rig.bus("can1").set_silent(false);
  s.d.tick(5);
  EXPECT_EQ(s.status().at("state"), "fault") << "a fault never clears by itself";
  const json ok = s.ask(R"({"cmd":"reset"})");
  ASSERT_EQ(ok.at("ok"), true) << ok.dump();
  EXPECT_EQ(ok["cleared"]["reason"], "feedback_timeout");
  EXPECT_EQ(ok["state"], "running");
  st = s.status();
  EXPECT_EQ(st.at("fault"), nullptr) << st.dump();
  EXPECT_EQ(st.at("state"), "running");
  EXPECT_EQ(s.ask(R"({"cmd":"set","joint":"cia5","position":0.6})").at("ok"), true);
  s.d.tick(2500);
  EXPECT_NEAR(s.d.rig.drive("can1", 5).position_rad(), 0.6, 0.01) << "controlled again";
}

// --- stop -----------------------------------------------------------------------------------

TEST(ControlServer, StopMakesTheNextCycleSendTheDisableFramesAndEndsServing) {
  ServedDaemon s;
  EXPECT_FALSE(s.server.stop_requested());
  s.d.rig.clear_sent();
  EXPECT_EQ(s.ask(R"({"cmd":"stop"})"), json({{"ok", true}}));
  EXPECT_TRUE(s.server.stop_requested());
  EXPECT_TRUE(s.d.rig.bus("can0").sent().empty()) << "the control thread, not the server, sends the stop sequence";
  // The very next cycle is the first of the stop sequence: each MIT drive brakes on its own kd
  // (the damp reaction: 10 torque_limit / velocity_limit = 1.5 N m s/rad), no host torque.
  s.d.tick(1);
  const auto first = s.d.rig.bus("can0").sent();
  ASSERT_EQ(first.size(), 2u);
  const auto limits = *drivers::mit::model_limits("AK80-6");
  for (const can::Frame& f : first) {
    const auto c = drivers::mit::decode_command(limits, f.payload());
    ASSERT_TRUE(c.has_value());
    EXPECT_NEAR(c->kd_nm_s_per_rad, 1.5, 5.0 / 4095);
    EXPECT_EQ(c->kp_nm_per_rad, 0.0);
  }
  const std::atomic<bool> never{false};
  const auto t0 = std::chrono::steady_clock::now();
  s.server.serve(never);  // returns at once: a stop was requested
  EXPECT_LT(std::chrono::steady_clock::now() - t0, std::chrono::seconds(5));
  // The joints hold still: seen at rest on 10 samples (the first cycle the first), then
  // loop.stop_cycles (3) cycles of disable frames.
  s.d.tick(9);
  EXPECT_EQ(s.status().at("state"), "stopping");
  s.d.tick(3);
  EXPECT_EQ(s.status().at("state"), "stopped") << "after loop.stop_cycles cycles of disable frames";
  const auto sent = s.d.rig.bus("can0").sent();
  ASSERT_EQ(sent.size(), 2u * 10 + 4u * 3u) << "10 cycles of braking, 3 of disable frames, then nothing";
  for (std::size_t k = 20; k < sent.size(); k += 2) {
    const std::uint32_t node = (k / 2) % 2 == 0 ? 1 : 2;
    EXPECT_TRUE(wire::is_mit_zero_command(sent[k], node, "AK80-6")) << k;
    EXPECT_TRUE(wire::is_mit_special(sent[k + 1], node, drivers::mit::MitSpecial::kExitMotorMode)) << k;
  }
  EXPECT_FALSE(s.d.rig.drive("can0", 1).enabled());
}

// --- malformed requests ---------------------------------------------------------------------

TEST(ControlServer, MalformedJsonAndNonObjectRequestsAreErrors) {
  ServedDaemon s;
  const std::string not_json = "request is not valid JSON (expected one object per line, e.g. {\"cmd\":\"status\"})";
  const std::string not_object = "request must be a JSON object, e.g. {\"cmd\":\"status\"}";
  for (const char* line : {"", "{", "status", "{\"cmd\":\"status\"", "{'cmd':'status'}", "{\"cmd\":\"status\"}}"}) {
    SCOPED_TRACE(line);
    expect_error(s.ask(line), not_json);
  }
  for (const char* line : {"[1, 2]", "42", "\"status\"", "null", "[{\"cmd\":\"status\"}]"}) {
    SCOPED_TRACE(line);
    expect_error(s.ask(line), not_object);
  }
}

TEST(ControlServer, MissingOrUnknownCmdIsAnErrorListingTheAcceptedOnes) {
  ServedDaemon s;
  const std::string missing = "missing \"cmd\" (accepted: status, set, reset, stop, subscribe)";
  expect_error(s.ask("{}"), missing);
  expect_error(s.ask(R"({"command":"status"})"), missing);
  expect_error(s.ask(R"({"cmd":1})"), "\"cmd\" must be a string, got number 1 (accepted: status, set, reset, stop, subscribe)");
  expect_error(s.ask(R"({"cmd":null})"), "\"cmd\" must be a string, got null (accepted: status, set, reset, stop, subscribe)");
  expect_error(s.ask(R"({"cmd":"fly"})"), "unknown cmd 'fly' (accepted: status, set, reset, stop, subscribe)");
  expect_error(s.ask(R"({"cmd":"STATUS"})"),
               "unknown cmd 'STATUS': did you mean \"status\"? (accepted: status, set, reset, stop, subscribe)");
  expect_error(s.ask(R"({"cmd":"stpo"})"), "unknown cmd 'stpo': did you mean \"stop\"? (accepted: status, set, reset, stop, subscribe)");
  EXPECT_FALSE(s.server.stop_requested());
}

// The parser alone would keep the last of two equal keys, and ignore unknown ones.
TEST(ControlServer, DuplicateAndUnknownKeysAreRefusedByNameAndChangeNothing) {
  ServedDaemon s;
  const servoloop::Setpoint before = s.d.setpoint(0);
  expect_error(s.ask(R"({"cmd":"status","cmd":"stop"})"), "duplicate key \"cmd\" (each key may appear once)");
  EXPECT_FALSE(s.server.stop_requested()) << "the second cmd did not win";
  expect_error(s.ask(R"({"cmd":"set","joint":"shoulder","position":0.1,"position":2.5})"),
               "duplicate key \"position\" (each key may appear once)");
  expect_error(s.ask(R"({"cmd":"set","joint":"shoulder","position":0.1,"velocty":1.0})"),
               "unknown key \"velocty\" in 'set': did you mean \"velocity\"? "
               "(accepted: cmd, joint, position, velocity, torque_ff)");
  expect_error(s.ask(R"({"cmd":"set","joint":"shoulder","position":0.1,"gain":{"a":1,"a":2}})"),
               "duplicate key \"a\" (each key may appear once)");
  expect_error(s.ask(R"({"cmd":"set","joint":"shoulder","position":0.1,"acceleration":1.0})"),
               "unknown key \"acceleration\" in 'set' (accepted: cmd, joint, position, velocity, torque_ff)");
  expect_error(s.ask(R"({"cmd":"stop","now":true})"), "unknown key \"now\" in 'stop' (accepted: cmd)");
  EXPECT_FALSE(s.server.stop_requested()) << "a refused stop does not stop";
  expect_error(s.ask(R"({"cmd":"status","joint":"shoulder"})"), "unknown key \"joint\" in 'status' (accepted: cmd)");
  expect_same_setpoint(s.d.setpoint(0), before);
  // The same keys in separate objects are not duplicates, and a clean request still works.
  EXPECT_EQ(s.ask(R"({"cmd":"set","joint":"shoulder","position":0.2})").at("ok"), true);
  EXPECT_EQ(s.d.setpoint(0).position_rad, 0.2);
}

// --- the socket and telemetry ---------------------------------------------------------------

TEST(ControlServer, ServesNewlineDelimitedRequestsOverItsUnixSocketUntilAStop) {
  const fs::path path = unique_socket_path();
  LockstepDaemon d(config_text(), kSpecs);
  d.runtime.enable(std::chrono::milliseconds(5000));
  d.tick(10);
  std::atomic<int> ticks{0};
  daemon::ControlServer server(d.runtime, {path, 0600});
  EXPECT_EQ(fs::status(path).permissions() & fs::perms::all, fs::perms::owner_read | fs::perms::owner_write);
  server.on_tick([&] { ++ticks; });
  const std::atomic<bool> never{false};
  std::thread serving([&] { server.serve(never); });  // the test thread leaves the daemon alone meanwhile

  const int fd = connect_client(path);
  // Two requests in one write, the third split across writes.
  const std::string first = "{\"cmd\":\"status\"}\n{\"cmd\":\"set\",\"joint\":\"elbow\",\"position\":0.4}\n{\"cmd\":";
  ASSERT_EQ(::write(fd, first.data(), first.size()), static_cast<ssize_t>(first.size()));
  std::string buffer;
  const json status = json::parse(read_line(fd, buffer));
  EXPECT_EQ(status.at("state"), "running");
  EXPECT_EQ(status.at("cycle"), 9);
  EXPECT_EQ(read_line(fd, buffer), R"({"ok":true})");
  const std::string rest = "\"stop\"}\n";
  ASSERT_EQ(::write(fd, rest.data(), rest.size()), static_cast<ssize_t>(rest.size()));
  EXPECT_EQ(read_line(fd, buffer), R"({"ok":true})");
  serving.join();  // the stop ended serve()
  ::close(fd);
  EXPECT_TRUE(server.stop_requested());
  EXPECT_GE(ticks.load(), 1);
  expect_same_setpoint(d.setpoint(1), {0.4, 0.0, 0.0, 0.0});
}

// --- bounded clients ------------------------------------------------------------------------

// What a closed client reads: the server's last line (if any), then end of file.
std::string read_until_closed(int fd) {
  std::string all;
  char chunk[65536];
  for (;;) {
    const ssize_t n = ::read(fd, chunk, sizeof(chunk));
    if (n <= 0) return n == 0 ? all : all + "<" + std::strerror(errno) + ">";
    all.append(chunk, static_cast<std::size_t>(n));
  }
}

// serve() on its own thread, as in servoloopd; stopped and joined when it goes.
struct Serving {
  LockstepDaemon d{config_text(), kSpecs};
  const fs::path path;
  std::atomic<bool> stop{false};
  std::unique_ptr<daemon::ControlServer> server;
  std::thread thread;

  explicit Serving(daemon::ServerParams params) : path(params.socket_path) {
    d.runtime.enable(std::chrono::milliseconds(5000));
    d.tick(10);
    server = std::make_unique<daemon::ControlServer>(d.runtime, std::move(params));
    thread = std::thread([this] { server->serve(stop); });
  }
  ~Serving() {
    stop = true;
    thread.join();
  }
  json status() {
    const int fd = connect_client(path);
    std::string buffer;
    json st = request(fd, buffer, R"({"cmd":"status"})");
    ::close(fd);
    return st;
  }
};

// Default limits on a fresh socket path.
daemon::ServerParams fresh_params() {
  daemon::ServerParams p;
  p.socket_path = unique_socket_path();
  return p;
}

TEST(ControlServer, APathThatIsNotASocketIsNeitherRemovedNorServed) {
  const fs::path path = unique_socket_path();
  { std::ofstream(path) << "someone's file\n"; }
  LockstepDaemon d(config_text(), kSpecs);
  try {
    daemon::ControlServer server(d.runtime, {path});
    ADD_FAILURE() << "served over a regular file";
  } catch (const servoloop::Error& e) {
    EXPECT_EQ(std::string(e.what()), "'" + path.string() + "' exists and is not a socket; not removing it");
  }
  std::ifstream in(path);
  std::string text;
  std::getline(in, text);
  EXPECT_EQ(text, "someone's file");
  fs::remove(path);
}

TEST(ControlServer, TheSocketFileNeverHasMoreThanItsModeEvenUnderAPermissiveUmask) {
  const fs::path path = unique_socket_path();
  LockstepDaemon d(config_text(), kSpecs);
  const mode_t old = ::umask(0);
  daemon::ControlServer server(d.runtime, {path, 0600});
  ::umask(old);
  EXPECT_EQ(fs::status(path).permissions() & fs::perms::all, fs::perms::owner_read | fs::perms::owner_write);
}

TEST(ControlServer, ServerLimitsDefaultToTheSocketTablesDefaults) {
  const daemon::ServerParams p = daemon::server_params(daemon::SocketConfig{});
  const daemon::ServerParams q;
  EXPECT_EQ(p.max_clients, q.max_clients);
  EXPECT_EQ(p.max_unread_bytes, q.max_unread_bytes);
  EXPECT_EQ(p.idle_timeout_ms, q.idle_timeout_ms);
  EXPECT_EQ(p.socket_mode, q.socket_mode);
}

// A client that sends requests and never reads its replies: the kernel's socket buffer fills,
// then the server's own queue for it, and at max_unread_bytes it is dropped.
TEST(ControlServer, AClientThatNeverReadsIsDroppedOnceItsUnreadRepliesPassTheLimit) {
  daemon::ServerParams p = fresh_params();
  p.max_unread_bytes = 16384;
  Serving s(p);
  const int hog = connect_client(s.path);
  const std::string req = "{\"cmd\":\"status\"}\n";
  std::size_t sent = 0;
  for (int i = 0; i < 20000; ++i) {  // about 4 MB of replies asked for
    if (::send(hog, req.data(), req.size(), MSG_NOSIGNAL) < 0) break;  // dropped: EPIPE / ECONNRESET
    ++sent;
  }
  const json st = [&] {
    for (int i = 0; i < 500; ++i) {
      const json j = s.status();
      if (j.at("server").at("dropped_unread") == 1) return j;
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    return s.status();
  }();
  ::close(hog);
  EXPECT_EQ(st.at("ok"), true) << "another client is answered";
  EXPECT_EQ(st.at("server").at("dropped_unread"), 1) << st.at("server").dump();
  EXPECT_LT(sent, 20000u) << "the hog's connection ended before it had sent everything";
}

TEST(ControlServer, AnIdleClientIsClosedAfterTheIdleTimeoutAndToldWhy) {
  daemon::ServerParams p = fresh_params();
  p.idle_timeout_ms = 200;
  Serving s(p);
  const int idle = connect_client(s.path);
  std::string buffer;
  EXPECT_EQ(request(idle, buffer, R"({"cmd":"set","joint":"elbow","position":0.1})").at("ok"), true);
  const auto t0 = std::chrono::steady_clock::now();
  const std::string last = read_until_closed(idle);
  const double waited_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  ::close(idle);
  EXPECT_EQ(last, R"({"error":"closed: no request for socket.idle_timeout_ms = 200 ms","ok":false})"
                  "\n");
  EXPECT_GE(waited_ms, 150.0) << "not before its time (the timer starts at the last request)";
  EXPECT_EQ(s.status().at("server").at("dropped_idle"), 1);
}

// 100 connections that stay open and say nothing (or keep talking) cannot lock the operator out:
// a new client replaces the one quiet for longest.
TEST(ControlServer, AFullClientTableMakesRoomForANewClientByClosingTheQuietestOne) {
  daemon::ServerParams p = fresh_params();
  p.max_clients = 4;
  Serving s(p);
  std::vector<int> squatters;
  for (int i = 0; i < 100; ++i) squatters.push_back(connect_client(s.path));
  // The operator's client: connected after them all, so never the quietest.
  const auto t0 = std::chrono::steady_clock::now();
  const int op = connect_client(s.path);
  std::string buffer;
  const json st = request(op, buffer, R"({"cmd":"status"})");
  const double took_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_EQ(st.at("ok"), true);
  EXPECT_EQ(st.at("server").at("clients"), 4);
  EXPECT_EQ(st.at("server").at("accepted"), 101);
  EXPECT_EQ(st.at("server").at("evicted"), 97);
  std::printf("operator's status with 100 squatters: %.1f ms\n", took_ms);
  // The first squatter was closed with the reason; the last three are still connected.
  EXPECT_EQ(read_until_closed(squatters[0]),
            R"({"error":"closed: the client table is full (socket.max_clients = 4) and this client was quiet for longest","ok":false})"
            "\n");
  std::string b2;
  EXPECT_EQ(request(squatters[99], b2, R"({"cmd":"stop"})").at("ok"), true) << "a connected one may still stop";
  for (int fd : squatters) ::close(fd);
  ::close(op);
}

TEST(ControlServer, TelemetryOfTheLoopMatchesTheStatusAndGoesToCsvDecimated) {
  ServedDaemon s;  // 100 cycles, [telemetry] decimation = 2
  const fs::path csv = fs::temp_directory_path() / ("servoloop-test-" + std::to_string(::getpid()) + ".csv");
  {
    daemon::TelemetryWriter writer(csv, {"shoulder", "elbow", "cia5"});
    s.server.report_telemetry(&writer);
    EXPECT_EQ(writer.drain(s.d.runtime.loop().telemetry()), 50u) << "cycles 0, 2, .., 98";
    ASSERT_EQ(s.ask(R"({"cmd":"set","joint":"shoulder","position":0.7})").at("ok"), true);
    s.d.tick(11);
    rt::TelemetryRecord last;
    std::size_t n = 0;
    while (s.d.runtime.loop().telemetry().pop(last)) ++n;
    EXPECT_EQ(n, 6u) << "cycles 100, 102, .., 110";
    const json st = s.status();
    EXPECT_EQ(last.cycle, 110u);
    EXPECT_EQ(st.at("cycle"), 110);
    EXPECT_EQ(last.state, rt::LoopState::kRunning);
    EXPECT_EQ(last.joint_count, 3u);
    EXPECT_EQ(last.joints[0].setpoint_rad, 0.7);
    EXPECT_EQ(last.joints[0].position_rad, st["joints"][0]["position"].get<double>());
    EXPECT_EQ(last.joints[0].command_nm, st["joints"][0]["command"].get<double>());
    EXPECT_GT(last.joints[0].command_nm, 1.0) << "kp 25 towards a setpoint 0.6 rad away, clamped at 3";
    // A fault goes to the CSV by its status name.
    s.d.rig.bus("can1").set_silent(true);
    s.d.tick(30);
    EXPECT_EQ(writer.drain(s.d.runtime.loop().telemetry()), 15u);
    writer.sync();
    const json t = s.status().at("telemetry");
    EXPECT_EQ(t, json({{"path", csv.string()}, {"rotated_to", nullptr}, {"records", 65}, {"rows_written", 65},
                       {"rows_lost", 0}, {"bytes_written", fs::file_size(csv)}, {"write_errors", 0},
                       {"last_error", nullptr}, {"fsyncs", 1}}))
        << "the 6 records popped by hand never reached the writer";
    s.server.report_telemetry(nullptr);
  }
  std::ifstream in(csv);
  std::string header, line;
  std::getline(in, header);
  EXPECT_EQ(header.rfind("t_s,cycle,wake_latency_us,compute_us,state,fault,shoulder.setpoint,", 0), 0u) << header;
  EXPECT_NE(header.find(",cia5.feedback_age"), std::string::npos);
  std::size_t rows = 0;
  std::vector<std::string> faults;
  while (std::getline(in, line)) {
    ++rows;
    std::size_t at = 0;
    for (int comma = 0; comma < 5; ++comma) at = line.find(',', at) + 1;
    faults.push_back(line.substr(at, line.find(',', at) - at));
  }
  EXPECT_EQ(rows, 50u + 15u);
  EXPECT_EQ(faults.front(), "none");
  EXPECT_EQ(faults.back(), "feedback_timeout");
  fs::remove(csv);
}

}  // namespace
