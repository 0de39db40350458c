// SocketCanBus against the real kernel. Error paths run everywhere (also on hosts whose kernel
// has no CAN); the vcan tests skip unless vcan0 exists, i.e. inside the vcan harness.
#include <fcntl.h>
#include <gtest/gtest.h>
#include <linux/can.h>
#include <linux/can/error.h>
#include <net/if.h>
#include <sys/socket.h>
#include <unistd.h>

#include <array>
#include <chrono>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <optional>
#include <random>
#include <string>
#include <vector>

#include "alloc_counter.hpp"
#include "servoloop/can/socketcan_bus.hpp"
#include "servoloop/core/error.hpp"
#include "servoloop/core/time.hpp"

namespace servoloop::can {
namespace {

namespace fs = std::filesystem;

bool kernel_has_can() {
  const int fd = ::socket(PF_CAN, SOCK_RAW, CAN_RAW);
  if (fd < 0) return false;
  ::close(fd);
  return true;
}

std::optional<int> read_int(const fs::path& p) {
  std::ifstream in(p);
  int v = 0;
  if (in >> v) return v;
  return std::nullopt;
}

bool is_can_interface(const std::string& name) {
  return read_int(fs::path("/sys/class/net") / name / "type") == 280;  // ARPHRD_CAN
}

/// A CAN interface (vcan) whose MTU is `mtu`, or "" if none.
std::string can_interface_with_mtu(int mtu) {
  std::error_code ec;
  for (const auto& e : fs::directory_iterator("/sys/class/net", ec)) {
    const std::string name = e.path().filename().string();
    if (is_can_interface(name) && read_int(e.path() / "mtu") == mtu) return name;
  }
  return "";
}

std::string open_error(std::string_view iface, SocketCanOptions o = {}) {
  try {
    SocketCanBus bus(iface, std::move(o));
  } catch (const CanError& e) {
    return e.what();
  }
  return "";
}

TEST(SocketCanBusErrors, UnknownInterfaceNamesItAndTheFix) {
  if (!kernel_has_can()) GTEST_SKIP() << "needs a kernel with SocketCAN (see KernelWithoutCanSaysSo)";
  const std::string msg = open_error("nosuchcan7");
  ASSERT_FALSE(msg.empty()) << "opening a missing interface must throw CanError";
  EXPECT_NE(msg.find("'nosuchcan7'"), std::string::npos) << msg;
  EXPECT_NE(msg.find("servoloop vcan"), std::string::npos) << msg;
  EXPECT_NE(msg.find("ip link"), std::string::npos) << msg;
}

TEST(SocketCanBusErrors, BadInterfaceNames) {
  EXPECT_NE(open_error("").find("1 to 15 characters"), std::string::npos) << open_error("");
  const std::string long_name(40, 'x');
  EXPECT_NE(open_error(long_name).find(long_name), std::string::npos);
  EXPECT_THROW(SocketCanBus("can0", {.max_batch = 0}), CanError);
}

TEST(SocketCanBusErrors, KernelWithoutCanSaysSo) {
  if (kernel_has_can()) GTEST_SKIP() << "this kernel has SocketCAN";
  const std::string msg = open_error("vcan0");
  EXPECT_NE(msg.find("'vcan0'"), std::string::npos) << msg;
  EXPECT_NE(msg.find("no SocketCAN"), std::string::npos) << msg;
  EXPECT_NE(msg.find("servoloop vcan -- CMD"), std::string::npos) << msg;
  EXPECT_NE(msg.find("modprobe"), std::string::npos) << msg;
}

TEST(SocketCanBusErrors, NonCanInterfaceIsRefused) {
  if (!kernel_has_can()) GTEST_SKIP() << "needs a kernel with SocketCAN";
  const std::string msg = open_error("lo");
  EXPECT_NE(msg.find("'lo' is not a CAN interface"), std::string::npos) << msg;
}

// --- on a real vcan -----------------------------------------------------------------------

class VcanTest : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!fs::exists("/sys/class/net/vcan0")) GTEST_SKIP() << "no vcan0 (run inside tools/vcan-run)";
    if (read_int("/sys/class/net/vcan0/mtu") != CANFD_MTU) GTEST_SKIP() << "vcan0 is not FD-capable";
  }

  /// Receive until n frames arrived or a generous deadline passed (the UML guest is slow).
  static std::vector<Frame> receive_n(SocketCanBus& bus, std::size_t n) {
    std::vector<Frame> got;
    std::array<Frame, 32> buf{};
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(5);
    while (got.size() < n && std::chrono::steady_clock::now() < deadline) {
      if (!bus.wait_readable(100'000'000)) continue;
      const std::size_t k = bus.receive(buf);
      got.insert(got.end(), buf.begin(), buf.begin() + static_cast<std::ptrdiff_t>(k));
    }
    return got;
  }

  /// Nothing more arrives within a short while.
  static bool quiet(SocketCanBus& bus) { return !bus.wait_readable(200'000'000); }
};

std::vector<Frame> sample_frames() {
  const std::array<std::uint8_t, 64> bytes = [] {
    std::array<std::uint8_t, 64> a{};
    for (std::size_t i = 0; i < a.size(); ++i) a[i] = static_cast<std::uint8_t>(0xF0 ^ i);
    return a;
  }();
  Frame rtr;
  rtr.id = 0x7FF;
  rtr.rtr = true;
  rtr.len = 3;
  Frame empty;
  empty.id = 0;
  return {Frame::classic(0x123, std::span(bytes).first(8)),
          Frame::classic(0x1ABCDEF5, std::span(bytes).first(5), true),
          rtr,
          empty,
          Frame::canfd(0x456, std::span(bytes).first(12), false, true),
          Frame::canfd(0x1FFFFFFF, bytes, true, false)};
}

TEST_F(VcanTest, FramesArriveIntactWithTimestamps) {
  SocketCanBus tx("vcan0", {.fd = true}), rx("vcan0", {.fd = true});
  EXPECT_EQ(tx.interface(), "vcan0");
  EXPECT_GE(tx.fd(), 0);
  const auto sent = sample_frames();
  const std::int64_t before = realtime_ns();
  for (const Frame& f : sent) ASSERT_EQ(tx.send(f), SendStatus::kOk);
  const auto got = receive_n(rx, sent.size());
  EXPECT_EQ(got, sent);
  for (std::size_t i = 0; i < got.size(); ++i) {
    EXPECT_GE(got[i].timestamp_ns, before - 1'000'000'000) << i;
    EXPECT_LE(got[i].timestamp_ns, realtime_ns()) << i;
    if (i > 0) {
      EXPECT_GE(got[i].timestamp_ns, got[i - 1].timestamp_ns) << i;
    }
  }
  EXPECT_EQ(tx.counters().tx_frames, sent.size());
  EXPECT_EQ(rx.counters().rx_frames, sent.size());
  EXPECT_TRUE(quiet(tx)) << "own frames are not received by default";
}

TEST_F(VcanTest, BatchesBothWays) {
  SocketCanBus tx("vcan0", {.fd = true, .max_batch = 16}), rx("vcan0", {.fd = true, .max_batch = 8});
  std::mt19937 rng(7);
  std::vector<Frame> sent;
  for (int i = 0; i < 100; ++i) {
    std::array<std::uint8_t, 64> bytes{};
    for (auto& b : bytes) b = static_cast<std::uint8_t>(rng());
    sent.push_back(i % 2 ? Frame::classic(rng() & 0x7FF, std::span(bytes).first(rng() % 9))
                         : Frame::canfd(rng() & 0x1FFFFFFF, std::span(bytes).first(48), true, true));
  }
  ASSERT_EQ(tx.send_batch(sent), sent.size());
  EXPECT_EQ(receive_n(rx, sent.size()), sent);
}

TEST_F(VcanTest, BatchStopsAtTheFirstInvalidFrame) {
  SocketCanBus tx("vcan0"), rx("vcan0");
  const auto all = sample_frames();  // the last two are FD: invalid on a classic bus
  EXPECT_EQ(tx.send_batch(all), 4u);
  EXPECT_EQ(tx.counters().tx_invalid, 1u);
  EXPECT_EQ(receive_n(rx, 4), std::vector<Frame>(all.begin(), all.begin() + 4));
}

TEST_F(VcanTest, KernelFiltersSeparateStandardFromExtended) {
  SocketCanBus tx("vcan0");
  SocketCanBus rx("vcan0", {.filters = {Filter{0x100, 0x7F0, false}, Filter{0x18DA00F1, 0x1FFFFF00, true}}});
  const std::array<std::uint8_t, 1> one{1};
  const std::vector<Frame> sent{Frame::classic(0x105, one),        Frame::classic(0x205, one),
                                Frame::classic(0x105, one, true),  Frame::classic(0x18DA0012, one, true),
                                Frame::classic(0x18DB0012, one, true), Frame::classic(0x10F, one)};
  ASSERT_EQ(tx.send_batch(sent), sent.size());
  EXPECT_EQ(receive_n(rx, 3), (std::vector<Frame>{sent[0], sent[3], sent[5]}));
  EXPECT_TRUE(quiet(rx));
}

TEST_F(VcanTest, FdFrameOnClassicBusIsInvalid) {
  SocketCanBus classic("vcan0"), fd_rx("vcan0", {.fd = true});
  const auto frames = sample_frames();
  EXPECT_EQ(classic.send(frames[4]), SendStatus::kInvalid);
  EXPECT_EQ(classic.last_error(), EINVAL);
  EXPECT_EQ(classic.counters().tx_invalid, 1u);
  EXPECT_TRUE(quiet(fd_rx));
}

TEST_F(VcanTest, ClassicBusDoesNotSeeFdFrames) {
  SocketCanBus fd_tx("vcan0", {.fd = true}), classic("vcan0");
  const auto frames = sample_frames();
  ASSERT_EQ(fd_tx.send(frames[4]), SendStatus::kOk);
  ASSERT_EQ(fd_tx.send(frames[0]), SendStatus::kOk);
  EXPECT_EQ(receive_n(classic, 1), std::vector<Frame>{frames[0]});
}

TEST_F(VcanTest, FdNeedsAnFdMtu) {
  const std::string classic_if = can_interface_with_mtu(CAN_MTU);
  if (classic_if.empty()) GTEST_SKIP() << "no CAN interface with MTU 16";
  const std::string msg = open_error(classic_if, {.fd = true});
  EXPECT_NE(msg.find("MTU 16"), std::string::npos) << msg;
  EXPECT_NE(msg.find("mtu 72"), std::string::npos) << msg;
}

TEST_F(VcanTest, InvalidFilterIsRefused) {
  const std::string msg = open_error("vcan0", {.filters = {Filter{0x800, 0x7FF, false}}});
  EXPECT_NE(msg.find("filter 0"), std::string::npos) << msg;
  EXPECT_NE(msg.find("0x800"), std::string::npos) << msg;
}

TEST_F(VcanTest, ReceiveOwnAndLoopback) {
  SocketCanBus own("vcan0", {.receive_own = true}), silent("vcan0", {.loopback = false});
  SocketCanBus peer("vcan0");
  const Frame f = sample_frames()[0];
  ASSERT_EQ(own.send(f), SendStatus::kOk);
  EXPECT_EQ(receive_n(own, 1), std::vector<Frame>{f});
  EXPECT_EQ(receive_n(peer, 1), std::vector<Frame>{f});
  ASSERT_EQ(silent.send(f), SendStatus::kOk);
  EXPECT_TRUE(quiet(peer)) << "loopback=false: no local socket sees it";
}

/// A plain CAN_RAW socket on iface: the independent writer of error frames (as a controller
/// driver would deliver them) and of data frames.
class RawSocket {
 public:
  explicit RawSocket(const char* iface) : fd_(::socket(PF_CAN, SOCK_RAW, CAN_RAW)) {
    sockaddr_can addr{};
    addr.can_family = AF_CAN;
    addr.can_ifindex = static_cast<int>(if_nametoindex(iface));
    ok_ = fd_ >= 0 && ::bind(fd_, reinterpret_cast<sockaddr*>(&addr), sizeof(addr)) == 0;
  }
  ~RawSocket() {
    if (fd_ >= 0) ::close(fd_);
  }
  RawSocket(const RawSocket&) = delete;
  RawSocket& operator=(const RawSocket&) = delete;
  bool ok() const { return ok_; }
  bool write(canid_t id, std::vector<std::uint8_t> data = {}) const {
    can_frame f{};
    f.can_id = id;
    f.len = static_cast<__u8>(data.size());
    std::memcpy(f.data, data.data(), data.size());
    return ::write(fd_, &f, sizeof(f)) == static_cast<ssize_t>(sizeof(f));
  }

 private:
  int fd_;
  bool ok_ = false;
};

TEST_F(VcanTest, ErrorFramesAreDecodedIntoHealthAndDropped) {
  SocketCanBus rx("vcan0");
  const RawSocket raw("vcan0");
  ASSERT_TRUE(raw.ok());
  EXPECT_EQ(rx.health().state, BusState::kOk);
  // Passive with counters, then bus-off, then a data frame to know when all have arrived.
  ASSERT_TRUE(raw.write(CAN_ERR_FLAG | CAN_ERR_CRTL | CAN_ERR_CNT, {0, CAN_ERR_CRTL_TX_PASSIVE, 0, 0, 0, 0, 135, 3}));
  ASSERT_TRUE(raw.write(0x55));
  auto got = receive_n(rx, 1);
  ASSERT_EQ(got.size(), 1u);
  EXPECT_EQ(got[0].id, 0x55u);
  EXPECT_FALSE(got[0].error);
  EXPECT_EQ(rx.health().state, BusState::kPassive);
  EXPECT_EQ(rx.health().tx_error_count, 135);
  EXPECT_EQ(rx.health().rx_error_count, 3);
  ASSERT_TRUE(raw.write(CAN_ERR_FLAG | CAN_ERR_BUSOFF, std::vector<std::uint8_t>(8, 0)));
  ASSERT_TRUE(raw.write(0x56));
  ASSERT_EQ(receive_n(rx, 1).size(), 1u);
  EXPECT_EQ(rx.health().state, BusState::kBusOff);
  EXPECT_EQ(rx.health().bus_off_count, 1u);
  ASSERT_TRUE(raw.write(CAN_ERR_FLAG | CAN_ERR_RESTARTED, std::vector<std::uint8_t>(8, 0)));
  ASSERT_TRUE(raw.write(0x57));
  ASSERT_EQ(receive_n(rx, 1).size(), 1u);
  EXPECT_EQ(rx.health().state, BusState::kOk);
  EXPECT_EQ(rx.health().restart_count, 1u);
  EXPECT_EQ(rx.counters().rx_error_frames, 3u);
  EXPECT_EQ(rx.health().error_frames, 3u);
  EXPECT_EQ(rx.counters().rx_frames, 3u) << "error frames never reach the caller";
}

/// Takes an interface down for a test and always brings it back up.
class LinkDown {
 public:
  explicit LinkDown(std::string iface) : iface_(std::move(iface)) { set("down"); }
  ~LinkDown() { up(); }
  LinkDown(const LinkDown&) = delete;
  LinkDown& operator=(const LinkDown&) = delete;
  void up() {
    if (down_) set("up");
  }

 private:
  void set(const char* what) {
    const std::string cmd = "ip link set " + iface_ + " " + what;
    ASSERT_EQ(std::system(cmd.c_str()), 0) << cmd;
    down_ = std::string(what) == "down";
  }
  std::string iface_;
  bool down_ = false;
};

// vcan1 (tools/vcan-run --count 2), so that tests on vcan0 running meanwhile keep their link.
TEST_F(VcanTest, InterfaceDownIsKDownAndReopenBringsTheBusBack) {
  if (!fs::exists("/sys/class/net/vcan1")) GTEST_SKIP() << "needs vcan1 (tools/vcan-run --count 2)";
  SocketCanBus bus("vcan1"), peer("vcan1");
  const Frame f = sample_frames()[0];
  ASSERT_EQ(bus.send(f), SendStatus::kOk);
  ASSERT_EQ(receive_n(peer, 1).size(), 1u);
  {
    LinkDown link("vcan1");
    EXPECT_EQ(bus.send(f), SendStatus::kError);
    EXPECT_EQ(bus.last_error(), ENETDOWN);
    EXPECT_EQ(bus.health().state, BusState::kDown);
    EXPECT_EQ(bus.health().down_errno, ENETDOWN);
    EXPECT_TRUE(bus.needs_reopen());
    std::array<Frame, 4> out{};
    EXPECT_EQ(peer.receive(out), 0u);
    EXPECT_EQ(peer.health().state, BusState::kDown) << "the receive side learns it from the socket error";
    try {
      bus.reopen();
      ADD_FAILURE() << "reopen() of a down interface must throw";
    } catch (const CanError& e) {
      EXPECT_NE(std::string(e.what()).find("is down"), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find("ip link set vcan1 up"), std::string::npos) << e.what();
    }
    link.up();
    const int old_fd = bus.fd();
    bus.reopen();
    EXPECT_FALSE(bus.needs_reopen()) << "a reopened socket is waiting";
    EXPECT_EQ(bus.health().state, BusState::kDown) << "until the owner's next call adopts it";
    EXPECT_EQ(bus.send(f), SendStatus::kOk);
    EXPECT_EQ(bus.health().state, BusState::kOk);
    EXPECT_EQ(bus.health().reopen_count, 1u);
    // The owner's switch leaves the old socket open: the observer thread may be reading it
    // (counters()), and closing it there would let its number be reused under that read. The
    // observer's next call closes it.
    EXPECT_NE(bus.fd(), old_fd);
    EXPECT_NE(::fcntl(old_fd, F_GETFD), -1) << "still open after the owner adopted the new socket";
    (void)bus.counters();
    EXPECT_EQ(::fcntl(old_fd, F_GETFD), -1) << "closed by the observer's counters()";
    EXPECT_EQ(errno, EBADF);
  }
  peer.reopen();
  // The frame sent inside the block (after link.up()) may still be queued for the peer, on its
  // old socket or its new one depending on timing (it failed once in 20 so): drain it, then
  // the one frame sent after the peer's reopen must arrive exactly once.
  std::array<Frame, 8> stale{};
  while (!quiet(peer)) peer.receive(stale);
  ASSERT_EQ(bus.send(f), SendStatus::kOk);
  EXPECT_EQ(receive_n(peer, 1), std::vector<Frame>{f});
  EXPECT_TRUE(quiet(peer)) << "and nothing after it";
  EXPECT_EQ(peer.health().state, BusState::kOk);
}

TEST_F(VcanTest, OverflowIsCounted) {
  SocketCanBus tx("vcan0"), rx("vcan0", {.rcvbuf_bytes = 4096});  // the kernel doubles, min ~2 KiB
  const Frame f = sample_frames()[0];
  std::size_t sent = 0;
  for (int i = 0; i < 500; ++i) sent += tx.send(f) == SendStatus::kOk ? 1 : 0;
  std::array<Frame, 600> buf{};
  const std::size_t got = rx.receive(buf);
  ASSERT_LT(got, sent) << "a 4 KiB receive buffer cannot hold 500 frames";
  EXPECT_EQ(rx.counters().rx_overflow, sent - got) << "the kernel's count, read at once";
  ASSERT_EQ(tx.send(f), SendStatus::kOk);  // the next frame carries the count in SO_RXQ_OVFL
  ASSERT_EQ(receive_n(rx, 1).size(), 1u);
  EXPECT_EQ(rx.counters().rx_overflow, sent - got);
}

TEST_F(VcanTest, RealTimePathNeverAllocates) {
  SocketCanBus tx("vcan0", {.fd = true}), rx("vcan0", {.fd = true});
  const auto frames = sample_frames();
  std::array<Frame, 16> out{};
  std::size_t received = 0;
  {
    servoloop::test::AllocationGuard guard;
    for (int i = 0; i < 20; ++i) {
      tx.send(frames[static_cast<std::size_t>(i) % frames.size()]);
      tx.send_batch(frames);
      rx.wait_readable(50'000'000);
      received += rx.receive(out);
      (void)rx.counters();
    }
    EXPECT_EQ(guard.count(), 0u);
  }
  received += receive_n(rx, 20 * 7 - received).size();
  EXPECT_EQ(received, 20u * 7u);
}

TEST_F(VcanTest, MoveAndClose) {
  SocketCanBus a("vcan0"), peer("vcan0");
  const int fd = a.fd();
  SocketCanBus b(std::move(a));
  EXPECT_EQ(b.fd(), fd);
  EXPECT_FALSE(a.is_open());  // NOLINT(bugprone-use-after-move)
  const Frame f = sample_frames()[1];
  ASSERT_EQ(b.send(f), SendStatus::kOk);
  EXPECT_EQ(receive_n(peer, 1), std::vector<Frame>{f});
  b.close();
  EXPECT_EQ(b.send(f), SendStatus::kError);
  EXPECT_EQ(b.last_error(), EBADF);
  std::array<Frame, 4> out{};
  EXPECT_EQ(b.receive(out), 0u);
  EXPECT_FALSE(b.wait_readable(0));
}

}  // namespace
}  // namespace servoloop::can
