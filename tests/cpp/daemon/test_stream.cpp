// Stream: the control socket's "subscribe" (docs/daemon.md "Streaming") on a real ControlServer
// over its Unix socket, with the daemon's loop in lockstep on simulated drives (served_daemon.hpp)
// stepped by the serving thread at about real time, as servoloopd's control thread would run it.
// A subscriber gets the run header, then every Nth telemetry record by name, or the CAN frames;
// one that never reads is closed without costing the loop or the other subscribers a record.
#include <gtest/gtest.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdint>
#include <cstring>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <set>
#include <string>
#include <thread>
#include <tuple>
#include <vector>

#include "alloc_counter.hpp"
#include "servoloop/can/virtual_bus.hpp"
#include "servoloop/core/time.hpp"
#include "servoloop/daemon/control_server.hpp"
#include "servoloop/daemon/frame_tap.hpp"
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
using test::unique_socket_path;

// serve() on its own thread; each round it runs the loop up to real time (at most 100 cycles a
// round) and drains the telemetry ring into the writer, whose records go to the subscribers.
struct StreamServing {
  LockstepDaemon d;
  daemon::TelemetryWriter writer;  // no file: it only drains, for the subscribers
  daemon::ServerParams params;
  std::unique_ptr<daemon::ControlServer> server;
  std::atomic<bool> stop{false};
  std::thread thread;
  std::int64_t started_ns = 0;
  std::int64_t cycles_run = 0;

  explicit StreamServing(daemon::ServerParams p, const std::string& toml = config_text(),
                         const std::vector<std::string>& specs = kSpecs, bool enable = true)
      : d(toml, specs), writer("", names(d), buses(d)), params(std::move(p)) {
    if (params.socket_path.empty()) params.socket_path = unique_socket_path();
    if (enable) {
      d.runtime.enable(std::chrono::milliseconds(5000));
      d.tick(10);
    }
    server = std::make_unique<daemon::ControlServer>(d.runtime, params);
    server->report_telemetry(&writer);
    started_ns = monotonic_ns();
    if (enable) server->on_tick([this] { pace(); });
    thread = std::thread([this] { server->serve(stop); });
  }
  ~StreamServing() { end(); }

  // Stops serving (subscribers stay connected), then the server goes: they get what was queued
  // and the "end" line.
  void end() {
    if (thread.joinable()) {
      stop = true;
      thread.join();
    }
    server.reset();
  }

  void pace() {
    const std::int64_t due = (monotonic_ns() - started_ns) / d.runtime.loop().period_ns();
    const int n = static_cast<int>(std::min<std::int64_t>(due - cycles_run, 100));
    if (n <= 0) return;
    d.tick(n);
    cycles_run += n;
    writer.drain(d.runtime.loop().telemetry());
  }

  json status() const {
    const int fd = connect_client(params.socket_path);
    std::string buffer;
    json st = request(fd, buffer, R"({"cmd":"status"})");
    ::close(fd);
    return st;
  }

  static std::vector<std::string> names(const LockstepDaemon& d) {
    std::vector<std::string> out;
    for (const auto& j : d.runtime.config().joints) out.push_back(j.name);
    return out;
  }
  static std::vector<std::string> buses(const LockstepDaemon& d) {
    std::vector<std::string> out;
    for (const auto& b : d.runtime.config().buses) out.push_back(b.name);
    return out;
  }
};

// A subscriber on its own connection.
struct Subscriber {
  int fd;
  std::string buffer;
  json reply;

  Subscriber(const std::filesystem::path& path, const std::string& request_line) : fd(connect_client(path)) {
    reply = request(fd, buffer, request_line);
  }
  ~Subscriber() { ::close(fd); }
  json next() { return json::parse(read_line(fd, buffer), nullptr, false); }
};

void expect_error(const json& reply, const std::string& message) {
  EXPECT_EQ(reply.at("ok"), false) << reply.dump();
  EXPECT_EQ(reply.value("error", ""), message) << reply.dump();
}

// --- what a subscriber gets -------------------------------------------------------------------

TEST(Stream, SubscribeAnswersWithTheRunHeaderThenEveryNthRecordByName) {
  StreamServing s({});
  Subscriber sub(s.params.socket_path, R"({"cmd":"subscribe","decimation":5})");
  const json& r = sub.reply;
  ASSERT_EQ(r.at("ok"), true) << r.dump();
  EXPECT_EQ(r.at("subscribed"), json({{"records", true}, {"frames", false}, {"decimation", 5}, {"records_per_s", 100.0}}))
      << "1000 Hz / telemetry.decimation 2 / 5";
  const json& h = r.at("header");
  EXPECT_EQ(h.at("clock"), "CLOCK_MONOTONIC");
  EXPECT_GT(h.at("realtime_ns").get<std::int64_t>(), h.at("monotonic_ns").get<std::int64_t>());
  EXPECT_EQ(h.at("rate_hz"), 1000.0);
  EXPECT_EQ(h.at("telemetry_decimation"), 2);
  ASSERT_EQ(h.at("joints").size(), 3u);
  EXPECT_EQ(h["joints"][0], json({{"name", "shoulder"}, {"bus", "can0"}, {"protocol", "mit"}, {"node_id", 1}}));
  EXPECT_EQ(h["joints"][2], json({{"name", "cia5"}, {"bus", "can1"}, {"protocol", "cia402"}, {"node_id", 5}}));
  ASSERT_EQ(h.at("buses").size(), 2u);
  EXPECT_EQ(h["buses"][1].at("name"), "can1");
  EXPECT_EQ(h["buses"][1].at("interface"), "vcan1");
  EXPECT_EQ(h.at("units").at("position"), "rad");
  EXPECT_EQ(h.at("units").at("torque"), "N m");
  EXPECT_EQ(h.at("units").at("t_ns"), "ns");
  EXPECT_EQ(h.at("config").at("joints").at("elbow").at("controller").at("kp"), 25.0) << "the config as loaded";
  EXPECT_EQ(h.at("config").at("loop").at("rate_hz"), 1000.0);

  const double held[] = {0.1, -0.2, 0.3};
  const char* joints[] = {"shoulder", "elbow", "cia5"};
  std::vector<std::uint64_t> cycles;
  for (int i = 0; i < 30; ++i) {
    const json line = sub.next();
    ASSERT_EQ(line.value("kind", ""), "record") << line.dump();
    SCOPED_TRACE(line.dump());
    cycles.push_back(line.at("cycle").get<std::uint64_t>());
    EXPECT_EQ(line.at("t_ns").get<std::int64_t>(), static_cast<std::int64_t>(cycles.back()) * 1'000'000)
        << "lockstep: the deadline of cycle k is k ms";
    EXPECT_EQ(line.at("state"), "running");
    EXPECT_EQ(line.at("fault"), "none");
    EXPECT_GE(line.at("compute_us").get<double>(), 0.0);
    ASSERT_EQ(line.at("joints").size(), 3u);
    for (int j = 0; j < 3; ++j) {
      const json& js = line.at("joints").at(joints[j]);
      EXPECT_NEAR(js.at("position").get<double>(), held[j], 5e-3);
      EXPECT_NEAR(js.at("setpoint").get<double>(), held[j], 1e-3);
      for (const char* key : {"velocity", "torque", "command", "feedback_age"}) EXPECT_TRUE(js.contains(key)) << key;
    }
    EXPECT_EQ(line.at("bus_load_percent").size(), 2u);
  }
  for (std::size_t i = 1; i < cycles.size(); ++i) {
    EXPECT_EQ(cycles[i] - cycles[i - 1], 10u) << "every 5th record of every 2nd cycle, none lost";
  }
  const json st = s.status();
  EXPECT_EQ(st.at("server").at("subscribers"), 1);
  ASSERT_EQ(st.at("server").at("subscriptions").size(), 1u);
  const json& mine = st["server"]["subscriptions"][0];
  EXPECT_EQ(mine.at("decimation"), 5);
  EXPECT_EQ(mine.at("dropped"), 0);
  EXPECT_GE(mine.at("records_sent").get<std::uint64_t>(), 30u);
  EXPECT_EQ(st.at("server").at("stream_dropped"), 0);
}

TEST(Stream, AStatusOnTheSubscribedConnectionIsAnsweredAmongTheRecords) {
  StreamServing s({});
  Subscriber sub(s.params.socket_path, R"({"cmd":"subscribe","decimation":10})");
  ASSERT_EQ(sub.reply.at("ok"), true);
  const std::string ask = "{\"cmd\":\"status\"}\n";
  ASSERT_EQ(::send(sub.fd, ask.data(), ask.size(), MSG_NOSIGNAL), static_cast<ssize_t>(ask.size()));
  for (int i = 0; i < 1000; ++i) {
    const json line = sub.next();
    ASSERT_TRUE(line.is_object()) << "stream ended before the reply";
    if (line.contains("kind")) continue;
    EXPECT_EQ(line.at("ok"), true);
    EXPECT_EQ(line.at("state"), "running");
    EXPECT_EQ(line.at("server").at("subscribers"), 1);
    return;
  }
  ADD_FAILURE() << "no status reply among 1000 lines";
}

TEST(Stream, FramesTrueStreamsTheFramesTheLoopSendsAndReceivesAndTheTapStopsWithTheLastSubscriber) {
  StreamServing s({});
  EXPECT_FALSE(s.d.runtime.frame_tap().enabled()) << "off until someone asks";
  std::set<std::tuple<std::string, std::string, std::uint32_t>> seen;  // (bus, dir, id)
  {
    Subscriber sub(s.params.socket_path, R"({"cmd":"subscribe","records":false,"frames":true})");
    ASSERT_EQ(sub.reply.at("ok"), true) << sub.reply.dump();
    EXPECT_EQ(sub.reply.at("subscribed").at("frames"), true);
    EXPECT_EQ(sub.reply.at("subscribed").at("records_per_s"), 0.0);
    std::int64_t last_t = 0;
    for (int i = 0; i < 600; ++i) {
      const json f = sub.next();
      ASSERT_EQ(f.value("kind", ""), "frame") << f.dump() << " (records: false)";
      SCOPED_TRACE(f.dump());
      const std::string data = f.at("data");
      EXPECT_EQ(data.size(), 2 * f.at("len").get<std::size_t>()) << "the payload as hex";
      EXPECT_EQ(data.find_first_not_of("0123456789abcdef"), std::string::npos);
      EXPECT_GE(f.at("t_ns").get<std::int64_t>(), last_t) << "in the order the loop carried them";
      last_t = f.at("t_ns").get<std::int64_t>();
      EXPECT_EQ(f.at("extended"), false);
      seen.emplace(f.at("bus").get<std::string>(), f.at("dir").get<std::string>(), f.at("id").get<std::uint32_t>());
      if (f.at("bus") == "can1" && f.at("id") == 0x080) {
        EXPECT_EQ(f.at("dir"), "tx");
        EXPECT_EQ(f.at("len"), 0) << "SYNC";
      }
    }
    EXPECT_TRUE(s.d.runtime.frame_tap().enabled());
  }
  // What the daemon sends: MIT commands to nodes 1 and 2, CiA 402 RPDO1 to node 5 and SYNC; what
  // it reads: the MIT replies (to the host id 0) and node 5's TPDO1.
  for (const auto& want : {std::tuple{"can0", "tx", 1u}, std::tuple{"can0", "tx", 2u}, std::tuple{"can0", "rx", 0u},
                           std::tuple{"can1", "tx", 0x205u}, std::tuple{"can1", "tx", 0x080u},
                           std::tuple{"can1", "rx", 0x185u}}) {
    const auto [bus, dir, id] = want;
    EXPECT_TRUE(seen.count({bus, dir, id})) << bus << " " << dir << " id 0x" << std::hex << id;
  }
  // The subscriber went: the next rounds switch the tap off.
  for (int i = 0; i < 500 && s.status().at("server").at("subscribers") != 0; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  s.status();  // one more round after the one that saw it go
  EXPECT_FALSE(s.d.runtime.frame_tap().enabled());
  EXPECT_EQ(s.status().at("server").at("frames_dropped"), 0);
}

// --- a subscriber that does not read ------------------------------------------------------------

// The hog subscribes and never reads: the kernel's buffer fills, then its queue
// (max_unread_bytes); its lines are dropped, counted, and stream_stall_ms later it is closed. The
// reader beside it loses nothing to it: every record it misses is one the server counted as
// dropped for it, and its stream goes on after the hog is gone.
TEST(Stream, ASubscriberThatNeverReadsIsClosedAfterTheStallTimeWhileAnotherKeepsItsRecords) {
  daemon::ServerParams p;
  p.max_unread_bytes = 16384;
  p.stream_stall_ms = 300;
  StreamServing s(p);
  const int hog = connect_client(s.params.socket_path);
  const std::string sub = "{\"cmd\":\"subscribe\",\"frames\":true}\n";
  ASSERT_EQ(::send(hog, sub.data(), sub.size(), MSG_NOSIGNAL), static_cast<ssize_t>(sub.size()));

  std::mutex m;
  std::vector<std::uint64_t> cycles;
  std::string last_line;
  const int rfd = connect_client(s.params.socket_path);
  std::string rbuf;
  const json rreply = request(rfd, rbuf, R"({"cmd":"subscribe"})");
  ASSERT_EQ(rreply.at("ok"), true);
  std::thread reader([&] {
    for (;;) {
      const std::string line = read_line(rfd, rbuf);
      if (line.rfind("<read failed", 0) == 0) return;
      const json j = json::parse(line, nullptr, false);
      const std::lock_guard lock(m);
      last_line = line;
      if (j.is_object() && j.value("kind", "") == "record") cycles.push_back(j.at("cycle").get<std::uint64_t>());
    }
  });
  auto received = [&] {
    const std::lock_guard lock(m);
    return cycles.size();
  };

  json st;
  for (int i = 0; i < 3000; ++i) {  // up to a minute on a loaded machine
    st = s.status();
    if (st.at("server").at("dropped_stalled") == 1) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  ASSERT_EQ(st.at("server").at("dropped_stalled"), 1) << st.at("server").dump();
  EXPECT_GT(st.at("server").at("stream_dropped").get<std::uint64_t>(), 0u) << "the hog's full queue lost lines first";
  EXPECT_EQ(st.at("server").at("subscribers"), 1) << "the reader is still subscribed";
  EXPECT_EQ(st.at("counters").at("telemetry_dropped"), 0) << "the loop's ring was drained every round";
  EXPECT_EQ(st.at("timing").at("overruns"), 0);
  // The hog reads at last: what the kernel had buffered for it, then the end of the connection.
  char chunk[65536];
  std::size_t hog_bytes = 0;
  ssize_t n;
  while ((n = ::read(hog, chunk, sizeof(chunk))) > 0) hog_bytes += static_cast<std::size_t>(n);
  EXPECT_EQ(n, 0) << "closed by the server: " << std::strerror(errno);
  EXPECT_GT(hog_bytes, p.max_unread_bytes) << "what its socket buffer held; the queue behind it was discarded";
  ::close(hog);

  // The reader's stream goes on after the hog's close.
  const std::size_t at_close = received();
  for (int i = 0; i < 3000 && received() < at_close + 100; ++i) std::this_thread::sleep_for(std::chrono::milliseconds(10));
  EXPECT_GE(received(), at_close + 100);

  s.stop = true;
  s.thread.join();
  const json final_status = json::parse(s.server->handle_request(R"({"cmd":"status"})"));
  ASSERT_EQ(final_status.at("server").at("subscriptions").size(), 1u);
  const json mine = final_status["server"]["subscriptions"][0];
  s.end();  // the server goes: the reader gets what was queued, then "end", then the close
  reader.join();
  ::close(rfd);
  EXPECT_EQ(json::parse(last_line), json({{"kind", "end"}, {"reason", "servoloopd is stopping"}}));
  EXPECT_EQ(cycles.size(), mine.at("records_sent").get<std::uint64_t>());
  std::uint64_t missed = 0;
  for (std::size_t i = 1; i < cycles.size(); ++i) {
    ASSERT_GT(cycles[i], cycles[i - 1]);
    ASSERT_EQ((cycles[i] - cycles[i - 1]) % 2, 0u) << "telemetry.decimation 2";
    missed += (cycles[i] - cycles[i - 1]) / 2 - 1;
  }
  // Every gap is a counted drop; a slow reader (a sanitizer build) may also lose lines after its
  // last record, counted but leaving no gap.
  EXPECT_LE(missed, mine.at("dropped").get<std::uint64_t>()) << "every gap is a counted drop";
  std::printf("reader: %zu records, %llu dropped; hog read %zu bytes\n", cycles.size(),
              static_cast<unsigned long long>(missed), hog_bytes);
}

// --- bad requests -------------------------------------------------------------------------------

TEST(Stream, BadSubscribeArgumentsAreRefusedSayingWhatIsAcceptedAndSubscribeNothing) {
  StreamServing s({});
  const int fd = connect_client(s.params.socket_path);
  std::string buffer;
  const std::string range = "'decimation' must be an integer from 1 to 1000000, got ";
  expect_error(request(fd, buffer, R"({"cmd":"subscribe","decimation":0})"), range + "number 0");
  expect_error(request(fd, buffer, R"({"cmd":"subscribe","decimation":-3})"), range + "number -3");
  expect_error(request(fd, buffer, R"({"cmd":"subscribe","decimation":2.5})"), range + "number 2.5");
  expect_error(request(fd, buffer, R"({"cmd":"subscribe","decimation":1000001})"), range + "number 1000001");
  expect_error(request(fd, buffer, R"({"cmd":"subscribe","decimation":"10"})"), range + "string \"10\"");
  expect_error(request(fd, buffer, R"({"cmd":"subscribe","decimation":null})"), range + "null");
  expect_error(request(fd, buffer, R"({"cmd":"subscribe","records":"yes"})"),
               "'records' must be true or false, got string \"yes\"");
  expect_error(request(fd, buffer, R"({"cmd":"subscribe","frames":1})"), "'frames' must be true or false, got number 1");
  expect_error(request(fd, buffer, R"({"cmd":"subscribe","records":false})"),
               "'subscribe' with \"records\" and \"frames\" both false would stream nothing");
  expect_error(request(fd, buffer, R"({"cmd":"subscribe","decimaton":10})"),
               "unknown key \"decimaton\" in 'subscribe': did you mean \"decimation\"? (accepted: cmd, decimation, "
               "records, frames)");
  expect_error(request(fd, buffer, R"({"cmd":"subscribe","every":10})"),
               "unknown key \"every\" in 'subscribe' (accepted: cmd, decimation, records, frames)");
  // Nothing was subscribed: this connection still gets only replies.
  const json st = request(fd, buffer, R"({"cmd":"status"})");
  EXPECT_EQ(st.at("server").at("subscribers"), 0);
  EXPECT_TRUE(st.at("server").at("subscriptions").empty());
  ::close(fd);
  // The operator's in-process requests have no connection to stream to.
  expect_error(json::parse(s.server->handle_request(R"({"cmd":"subscribe"})")),
               "'subscribe' streams to a socket client; send it over the socket");
}

// At 2 kHz with every record published, decimation 1 would be 2000 lines/s: over the per-client
// limit; the refusal names the least decimation that fits.
TEST(Stream, MoreRecordsPerSecondThanTheLimitIsRefusedNamingTheDecimationThatFits) {
  const std::string toml = R"(
[loop]
rate_hz = 2000
feedback_timeout_ms = 20
priority = 0
lock_memory = false
[telemetry]
decimation = 1
[buses.can0]
interface = "vcan0"
[joints.j1]
bus = "can0"
protocol = "mit"
node_id = 1
model = "AK80-6"
position_limits = [-3.0, 3.0]
velocity_limit = 20.0
torque_limit = 3.0
[joints.j1.drive]
timeout_ms = 100
[joints.j1.controller]
type = "pid"
kp = 25.0
kd = 1.2
)";
  StreamServing s({}, toml, {kSpecs[0]}, /*enable=*/false);
  const int fd = connect_client(s.params.socket_path);
  std::string buffer;
  expect_error(request(fd, buffer, R"({"cmd":"subscribe"})"),
               "decimation 1 streams 2000 records/s (loop.rate_hz 2000 / telemetry.decimation 1); at most 1000 per "
               "client: ask for decimation >= 2");
  const json ok = request(fd, buffer, R"({"cmd":"subscribe","decimation":2})");
  EXPECT_EQ(ok.at("ok"), true) << ok.dump();
  EXPECT_EQ(ok.at("subscribed").at("records_per_s"), 1000.0);
  // Frames alone have no record rate to limit.
  const int fd2 = connect_client(s.params.socket_path);
  std::string b2;
  EXPECT_EQ(request(fd2, b2, R"({"cmd":"subscribe","records":false,"frames":true})").at("ok"), true);
  ::close(fd2);
  ::close(fd);
}

// --- the loop's side ----------------------------------------------------------------------------

// A tap nobody drains fills and then drops, counted; the sender never waits for it, and neither
// a tapped send nor a tapped receive allocates.
TEST(Stream, TheFrameTapNeverWaitsForItsReaderAndAllocatesNothing) {
  can::VirtualBusHub hub;
  daemon::FrameTap tap(64);
  daemon::TappedBus loop_side(std::make_unique<can::VirtualBus>(hub), tap, 1);
  can::VirtualBus drive_side(hub);
  const std::uint8_t bytes[3] = {0xde, 0xad, 0x01};
  const can::Frame f = can::Frame::classic(0x123, bytes);
  loop_side.send(f);  // off: not copied
  can::Frame in[4];
  drive_side.receive(in);
  EXPECT_EQ(tap.dropped(), 0u);
  daemon::TappedFrame got;
  EXPECT_FALSE(tap.pop(got));

  tap.enable(true);
  test::AllocationGuard guard;
  for (int i = 0; i < 1000; ++i) {
    ASSERT_EQ(loop_side.send(f), can::SendStatus::kOk);
    ASSERT_EQ(drive_side.receive(in), 1u);
    ASSERT_EQ(drive_side.send(can::Frame::classic(0x321, bytes)), can::SendStatus::kOk);
    ASSERT_EQ(loop_side.receive(in), 1u);
  }
  EXPECT_EQ(guard.count(), 0u);
  EXPECT_EQ(tap.dropped(), 2000u - 64u) << "the ring holds 64; the rest were dropped and counted";
  std::size_t popped = 0;
  while (tap.pop(got)) {
    EXPECT_EQ(got.bus, 1);
    EXPECT_EQ(got.received, popped % 2 == 1);
    EXPECT_EQ(got.frame.id, popped % 2 == 1 ? 0x321u : 0x123u);
    EXPECT_EQ(got.frame.len, 3);
    ++popped;
  }
  EXPECT_EQ(popped, 64u) << "the oldest 64, in order";
}

// The daemon's cycles with the tap on allocate nothing, and every frame of them is in the tap.
TEST(Stream, LoopCyclesWithTheTapOnAllocateNothing) {
  LockstepDaemon d(config_text(), kSpecs);
  d.runtime.enable(std::chrono::milliseconds(5000));
  d.tick(20);
  const rt::LoopStatus before = d.status();
  daemon::TappedFrame f;
  d.runtime.frame_tap().enable(true);
  {
    test::AllocationGuard guard;
    d.tick(100);
    EXPECT_EQ(guard.count(), 0u);
  }
  const rt::LoopStatus after = d.status();
  std::uint64_t tx = 0, rx = 0;
  while (d.runtime.frame_tap().pop(f)) ++(f.received ? rx : tx);
  EXPECT_EQ(d.runtime.frame_tap().dropped(), 0u);
  EXPECT_EQ(tx, after.tx_frames - before.tx_frames);
  EXPECT_EQ(rx, after.rx_frames - before.rx_frames);
  EXPECT_GE(tx, 400u) << "3 commands + RPDO + SYNC a cycle";
}

}  // namespace
