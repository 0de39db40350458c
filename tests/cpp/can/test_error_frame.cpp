// Error frames decoded against frames built the way the kernel builds them (linux/can/error.h
// and linux/can/dev.h's can_change_state / can_bus_off / can_restart), converted through the
// same kernel-struct decoder the socket uses; health transitions; the BusReopener's backoff.
#include <gtest/gtest.h>

#include <algorithm>
#include <linux/can.h>
#include <linux/can/error.h>

#include <cerrno>
#include <cstring>
#include <string>
#include <vector>

#include "alloc_counter.hpp"
#include "can/linux_frame.hpp"
#include "servoloop/can/bus_reopener.hpp"
#include "servoloop/can/error_frame.hpp"
#include "servoloop/core/error.hpp"

namespace servoloop::can {
namespace {

/// A kernel error frame: CAN_ERR_FLAG | classes, CAN_ERR_DLC bytes.
can_frame kernel_error(canid_t classes, std::vector<std::uint8_t> data = {}) {
  can_frame k{};
  k.can_id = CAN_ERR_FLAG | classes;
  k.len = CAN_ERR_DLC;
  // std::copy, not memcpy: an empty vector's data() may be null (UBSan flags memcpy from it).
  std::copy_n(data.begin(), std::min<std::size_t>(data.size(), CAN_ERR_DLC), k.data);
  return k;
}

/// What SocketCanBus makes of it: the kernel struct through detail::from_linux.
Frame received(const can_frame& k) {
  canfd_frame buf{};
  std::memcpy(&buf, &k, sizeof(k));
  Frame f;
  EXPECT_EQ(detail::from_linux(buf, CAN_MTU, f), detail::Decoded::kErrorFrame);
  return f;
}

CanErrorInfo decode(const can_frame& k) {
  const auto e = decode_error_frame(received(k));
  EXPECT_TRUE(e.has_value());
  return e.value_or(CanErrorInfo{});
}

BusHealth feed(BusHealth h, const can_frame& k) { return update_health(h, decode(k)); }

TEST(ErrorFrame, ConstantsAreTheKernels) {
  EXPECT_EQ(kErrTxTimeout, CAN_ERR_TX_TIMEOUT);
  EXPECT_EQ(kErrLostArbitration, CAN_ERR_LOSTARB);
  EXPECT_EQ(kErrController, CAN_ERR_CRTL);
  EXPECT_EQ(kErrProtocol, CAN_ERR_PROT);
  EXPECT_EQ(kErrTransceiver, CAN_ERR_TRX);
  EXPECT_EQ(kErrAck, CAN_ERR_ACK);
  EXPECT_EQ(kErrBusOff, CAN_ERR_BUSOFF);
  EXPECT_EQ(kErrBusError, CAN_ERR_BUSERROR);
  EXPECT_EQ(kErrRestarted, CAN_ERR_RESTARTED);
  EXPECT_EQ(kErrCounters, CAN_ERR_CNT);
  EXPECT_EQ(kErrClassMask, CAN_ERR_MASK);
  EXPECT_EQ(kCtrlRxOverflow, CAN_ERR_CRTL_RX_OVERFLOW);
  EXPECT_EQ(kCtrlTxOverflow, CAN_ERR_CRTL_TX_OVERFLOW);
  EXPECT_EQ(kCtrlRxWarning, CAN_ERR_CRTL_RX_WARNING);
  EXPECT_EQ(kCtrlTxWarning, CAN_ERR_CRTL_TX_WARNING);
  EXPECT_EQ(kCtrlRxPassive, CAN_ERR_CRTL_RX_PASSIVE);
  EXPECT_EQ(kCtrlTxPassive, CAN_ERR_CRTL_TX_PASSIVE);
  EXPECT_EQ(kCtrlActive, CAN_ERR_CRTL_ACTIVE);
  EXPECT_EQ(kErrorFrameLength, CAN_ERR_DLC);
}

TEST(ErrorFrame, EveryFieldComesFromItsByte) {
  // A protocol violation with counters, as e.g. the flexcan driver reports a stuff error.
  const auto e = decode(kernel_error(CAN_ERR_PROT | CAN_ERR_BUSERROR | CAN_ERR_CNT | CAN_ERR_LOSTARB,
                                     {7, CAN_ERR_CRTL_UNSPEC, CAN_ERR_PROT_STUFF, CAN_ERR_PROT_LOC_DATA,
                                      CAN_ERR_TRX_CANH_NO_WIRE, 0, 100, 5}));
  EXPECT_EQ(e.classes, CAN_ERR_PROT | CAN_ERR_BUSERROR | CAN_ERR_CNT | CAN_ERR_LOSTARB);
  EXPECT_EQ(e.arbitration_bit, 7);
  EXPECT_EQ(e.protocol_type, CAN_ERR_PROT_STUFF);
  EXPECT_EQ(e.protocol_location, CAN_ERR_PROT_LOC_DATA);
  EXPECT_EQ(e.transceiver, CAN_ERR_TRX_CANH_NO_WIRE);
  EXPECT_EQ(e.tx_error_count, 100);
  EXPECT_EQ(e.rx_error_count, 5);
  EXPECT_TRUE(e.has_counters);
  EXPECT_FALSE(e.bus_off());
  EXPECT_TRUE(e.has(kErrBusError));
}

TEST(ErrorFrame, DataFramesAndImpossibleLengthsAreRejected) {
  Frame data = Frame::classic(CAN_ERR_BUSOFF, std::vector<std::uint8_t>(8, 0));
  EXPECT_FALSE(decode_error_frame(data).has_value()) << "a data frame with the same id is no error frame";
  Frame e = make_error_frame(kErrBusOff);
  e.len = 9;
  EXPECT_FALSE(decode_error_frame(e).has_value());
  e.len = 3;  // shorter than the kernel sends: missing bytes read as 0
  ASSERT_TRUE(decode_error_frame(e).has_value());
  EXPECT_TRUE(decode_error_frame(e)->bus_off());
  // An error flag on an FD-sized kernel frame is malformed, not an error report.
  canfd_frame fd{};
  fd.can_id = CAN_ERR_FLAG | CAN_ERR_BUSOFF;
  fd.len = 8;
  Frame out;
  EXPECT_EQ(detail::from_linux(fd, CANFD_MTU, out), detail::Decoded::kInvalid);
  EXPECT_FALSE(make_error_frame(kErrBusOff).is_valid()) << "no bus may send an error frame";
}

TEST(ErrorFrame, MakeErrorFrameMatchesTheKernelLayout) {
  const Frame ours = make_error_frame(kErrController | kErrCounters, std::vector<std::uint8_t>{0, kCtrlTxPassive, 0, 0, 0, 0, 130, 2});
  const Frame kernels = received(kernel_error(CAN_ERR_CRTL | CAN_ERR_CNT, {0, CAN_ERR_CRTL_TX_PASSIVE, 0, 0, 0, 0, 130, 2}));
  EXPECT_EQ(ours, kernels);
}

// The kernel's can_change_state(): CAN_ERR_CRTL with the warning/passive/active bits of the new
// state, TEC/REC in data[6..7] (and CAN_ERR_CNT on recent kernels).
TEST(BusHealthTransitions, ControllerStatesFollowTheReports) {
  BusHealth h;
  EXPECT_EQ(h.state, BusState::kOk);
  h = feed(h, kernel_error(CAN_ERR_CRTL | CAN_ERR_CNT, {0, CAN_ERR_CRTL_TX_WARNING, 0, 0, 0, 0, 96, 0}));
  EXPECT_EQ(h.state, BusState::kWarning);
  EXPECT_EQ(h.tx_error_count, 96);
  h = feed(h, kernel_error(CAN_ERR_CRTL, {0, CAN_ERR_CRTL_RX_PASSIVE, 0, 0, 0, 0, 90, 128}));
  EXPECT_EQ(h.state, BusState::kPassive);
  EXPECT_EQ(h.rx_error_count, 128) << "counters without CAN_ERR_CNT (older kernels) are taken too";
  h = feed(h, kernel_error(CAN_ERR_CRTL, {0, CAN_ERR_CRTL_TX_WARNING}));
  EXPECT_EQ(h.state, BusState::kWarning) << "back down from passive";
  h = feed(h, kernel_error(CAN_ERR_CRTL | CAN_ERR_CNT, {0, CAN_ERR_CRTL_ACTIVE, 0, 0, 0, 0, 0, 0}));
  EXPECT_EQ(h.state, BusState::kOk);
  EXPECT_EQ(h.tx_error_count, 0);
  EXPECT_EQ(h.error_frames, 4u);
  EXPECT_EQ(h.last_error_classes, CAN_ERR_CRTL | CAN_ERR_CNT);
  EXPECT_EQ(h.last_controller, CAN_ERR_CRTL_ACTIVE);
}

TEST(BusHealthTransitions, BusOffHoldsUntilTheControllerRestarts) {
  BusHealth h = feed({}, kernel_error(CAN_ERR_BUSOFF));
  EXPECT_EQ(h.state, BusState::kBusOff);
  EXPECT_EQ(h.bus_off_count, 1u);
  h = feed(h, kernel_error(CAN_ERR_BUSOFF));  // repeated report: one entry
  h = feed(h, kernel_error(CAN_ERR_CRTL, {0, CAN_ERR_CRTL_ACTIVE}));
  h = feed(h, kernel_error(CAN_ERR_PROT | CAN_ERR_BUSERROR, {0, 0, CAN_ERR_PROT_BIT0}));
  EXPECT_EQ(h.state, BusState::kBusOff) << "only a restart leaves bus-off";
  EXPECT_EQ(h.bus_off_count, 1u);
  h = feed(h, kernel_error(CAN_ERR_RESTARTED));
  EXPECT_EQ(h.state, BusState::kOk);
  EXPECT_EQ(h.restart_count, 1u);
  h = feed(h, kernel_error(CAN_ERR_BUSOFF));
  EXPECT_EQ(h.bus_off_count, 2u);
}

TEST(BusHealthTransitions, OtherClassesAreRecordedButChangeNoState) {
  BusHealth h;
  for (canid_t c : {CAN_ERR_TX_TIMEOUT, CAN_ERR_LOSTARB, CAN_ERR_PROT, CAN_ERR_TRX, CAN_ERR_ACK, CAN_ERR_BUSERROR}) {
    h = feed(h, kernel_error(c));
    EXPECT_EQ(h.state, BusState::kOk) << c;
    EXPECT_EQ(h.last_error_classes, c);
  }
  h = feed(h, kernel_error(CAN_ERR_CRTL, {0, CAN_ERR_CRTL_RX_OVERFLOW}));
  h = feed(h, kernel_error(CAN_ERR_CRTL, {0, CAN_ERR_CRTL_TX_OVERFLOW}));
  EXPECT_EQ(h.controller_overflows, 2u);
  EXPECT_EQ(h.state, BusState::kOk) << "an overflow report announces no state";
}

TEST(BusHealthTransitions, DownHoldsUntilReopened) {
  BusHealth h = mark_down(feed({}, kernel_error(CAN_ERR_BUSOFF)), ENETDOWN);
  EXPECT_EQ(h.state, BusState::kDown);
  EXPECT_EQ(h.down_errno, ENETDOWN);
  h = feed(h, kernel_error(CAN_ERR_RESTARTED));
  EXPECT_EQ(h.state, BusState::kDown);
  h = mark_reopened(h);
  EXPECT_EQ(h.state, BusState::kOk);
  EXPECT_EQ(h.down_errno, 0);
  EXPECT_EQ(h.reopen_count, 1u);
  EXPECT_EQ(h.bus_off_count, 1u) << "totals survive a reopen";
  EXPECT_TRUE(is_adapter_gone(ENETDOWN));
  EXPECT_TRUE(is_adapter_gone(ENODEV));
  EXPECT_TRUE(is_adapter_gone(ENXIO));
  EXPECT_FALSE(is_adapter_gone(ENOBUFS));
  EXPECT_FALSE(is_adapter_gone(EAGAIN));
}

TEST(BusHealthTransitions, NamesAndNoAllocation) {
  EXPECT_EQ(to_string(BusState::kOk), "ok");
  EXPECT_EQ(to_string(BusState::kWarning), "warning");
  EXPECT_EQ(to_string(BusState::kPassive), "passive");
  EXPECT_EQ(to_string(BusState::kBusOff), "bus_off");
  EXPECT_EQ(to_string(BusState::kDown), "down");
  const Frame f = received(kernel_error(CAN_ERR_CRTL, {0, CAN_ERR_CRTL_TX_PASSIVE}));
  servoloop::test::AllocationGuard guard;
  BusHealth h;
  for (int i = 0; i < 100; ++i) h = update_health(h, *decode_error_frame(f));
  EXPECT_EQ(guard.count(), 0u);
  EXPECT_EQ(h.error_frames, 100u);
}

// --- BusReopener ---------------------------------------------------------------------------

/// A bus that is down until `fail_left` reopen attempts have failed.
class DownBus final : public Bus {
 public:
  int fail_left = 0;
  bool down = true;
  int reopen_calls = 0;
  SendStatus send(const Frame&) noexcept override { return down ? SendStatus::kError : SendStatus::kOk; }
  std::size_t receive(std::span<Frame>) noexcept override { return 0; }
  bool wait_readable(std::int64_t) noexcept override { return false; }
  BusCounters counters() const noexcept override { return {}; }
  int last_error() const noexcept override { return down ? ENETDOWN : 0; }
  bool needs_reopen() const noexcept override { return down; }
  void reopen() override {
    ++reopen_calls;
    if (fail_left-- > 0) throw CanError("interface 'x' not found");
    down = false;
  }
};

TEST(BusReopener, BacksOffExponentiallyUpToTheCapAndResetsAfterSuccess) {
  DownBus bus;
  bus.down = false;
  BusReopener r(bus, {.initial_ns = 100, .max_ns = 350, .factor = 2.0});
  EXPECT_EQ(r.poll(0), ReopenOutcome::kHealthy);
  EXPECT_EQ(bus.reopen_calls, 0);
  bus.down = true;
  bus.fail_left = 4;
  std::vector<std::int64_t> attempts_at;
  for (std::int64_t t = 1000; t < 3000 && bus.down; ++t) {
    const int before = bus.reopen_calls;
    const ReopenOutcome o = r.poll(t);
    if (bus.reopen_calls != before) attempts_at.push_back(t);
    if (o == ReopenOutcome::kFailed) {
      EXPECT_NE(r.last_failure().find("not found"), std::string::npos);
    }
  }
  // Immediately, then after 100, 200, 350 (capped from 400), 350.
  EXPECT_EQ(attempts_at, (std::vector<std::int64_t>{1000, 1100, 1300, 1650, 2000}));
  EXPECT_FALSE(bus.down);
  EXPECT_EQ(r.attempts(), 5u);
  EXPECT_EQ(r.reopens(), 1u);
  EXPECT_TRUE(r.last_failure().empty());
  EXPECT_EQ(r.current_delay_ns(), 100);
  bus.down = true;  // a second outage starts from the initial delay again
  bus.fail_left = 1;
  EXPECT_EQ(r.poll(5000), ReopenOutcome::kFailed);
  EXPECT_EQ(r.poll(5099), ReopenOutcome::kWaiting);
  EXPECT_EQ(r.poll(5100), ReopenOutcome::kReopened);
}

TEST(BusReopener, RejectsBadBackoffAndBusesThatCannotReopen) {
  DownBus bus;
  EXPECT_THROW(BusReopener(bus, {.initial_ns = 0}), ConfigError);
  EXPECT_THROW(BusReopener(bus, {.initial_ns = 10, .max_ns = 5}), ConfigError);
  EXPECT_THROW(BusReopener(bus, {.initial_ns = 10, .max_ns = 50, .factor = 0.5}), ConfigError);
  struct Plain final : Bus {
    SendStatus send(const Frame&) noexcept override { return SendStatus::kOk; }
    std::size_t receive(std::span<Frame>) noexcept override { return 0; }
    bool wait_readable(std::int64_t) noexcept override { return false; }
    BusCounters counters() const noexcept override { return {}; }
    int last_error() const noexcept override { return 0; }
  } plain;
  EXPECT_FALSE(plain.needs_reopen());
  EXPECT_EQ(plain.health().state, BusState::kOk);
  EXPECT_THROW(plain.reopen(), CanError);
  EXPECT_EQ(to_string(ReopenOutcome::kWaiting), "waiting");
}

}  // namespace
}  // namespace servoloop::can
