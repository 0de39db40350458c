// Frame lengths on the wire, against frames counted by hand from ISO 11898-1's formats, and the
// bus load of a cycle's traffic.
#include <gtest/gtest.h>

#include "servoloop/can/bus_load.hpp"

namespace {

using namespace servoloop::can;

// A classic 8-byte data frame with an 11-bit id: SOF 1, id 11, RTR 1, IDE 1, r0 1, DLC 4,
// data 64, CRC 15 (98 bits that are stuffed), CRC delimiter 1, ACK 2, EOF 7, interframe 3: 111.
// At most one stuff bit per 4 bits after the first of the 98: 24 more, 135.
TEST(BusLoad, AClassicEightByteFrameIs111BitsAnd135AtWorst) {
  const FrameShape f{.len = 8};
  EXPECT_EQ(frame_bits(f, false).nominal, 111);
  EXPECT_EQ(frame_bits(f, true).nominal, 135);
  EXPECT_EQ(frame_bits(f, true).data, 0);
  EXPECT_DOUBLE_EQ(frame_time_s(f, {1e6, 1e6}, true), 135e-6);
  EXPECT_DOUBLE_EQ(frame_time_s(f, {500e3, 500e3}, false), 222e-6);
}

// No data: 34 stuffed bits (8 stuff bits at worst) + 13: 47 and 55. A SYNC is this frame.
TEST(BusLoad, AnEmptyClassicFrameIs47BitsAnd55AtWorst) {
  EXPECT_EQ(frame_bits({.len = 0}, false).nominal, 47);
  EXPECT_EQ(frame_bits({.len = 0}, true).nominal, 55);
}

// A 29-bit id adds SRR, IDE, 18 id bits and r1: 20 more stuffed bits. 8 bytes: 131, and
// (54 + 64 - 1) / 4 = 29 stuff bits: 160.
TEST(BusLoad, AnExtendedEightByteFrameIs131BitsAnd160AtWorst) {
  EXPECT_EQ(frame_bits({.extended = true, .len = 8}, false).nominal, 131);
  EXPECT_EQ(frame_bits({.extended = true, .len = 8}, true).nominal, 160);
}

// CAN FD, 11-bit id, 64 bytes with bit rate switch. Arbitration phase at the nominal rate: SOF,
// id 11, RRS, IDE, FDF, res, BRS = 17, plus ACK 2, EOF 7 and interframe 3: 29. Data phase: ESI,
// DLC 4, data 512, stuff count 4, CRC 21, CRC delimiter 1 = 543, with the fixed stuff bits of the
// CRC field (one before the stuff count and one every 4 bits after it: 2 + 21/4 = 7): 550.
// Worst case: the SOF..data bits (17 + 5 + 512 = 534) carry up to 133 stuff bits, 4 of them in
// the 17 arbitration bits: 33 nominal and 679 data bits.
TEST(BusLoad, ACanFdSixtyFourByteFrameSplitsItsBitsBetweenTheTwoRates) {
  const FrameShape f{.fd = true, .brs = true, .len = 64};
  EXPECT_EQ(frame_bits(f, false).nominal, 29);
  EXPECT_EQ(frame_bits(f, false).data, 550);
  EXPECT_EQ(frame_bits(f, true).nominal, 33);
  EXPECT_EQ(frame_bits(f, true).data, 679);
  EXPECT_DOUBLE_EQ(frame_time_s(f, {500e3, 2e6}, false), 29 / 500e3 + 550 / 2e6);
  // Up to 16 bytes the CRC is 17 bits: 8 bytes, 97 data bits without stuffing (1 + 4 + 64 + 4 + 17
  // + 6 fixed + 1).
  EXPECT_EQ(frame_bits({.fd = true, .brs = true, .len = 8}, false).data, 97);
}

TEST(BusLoad, WithoutBitRateSwitchAnFdFrameRunsWhollyAtTheNominalRate) {
  const FrameBits b = frame_bits({.fd = true, .brs = false, .len = 8}, false);
  EXPECT_EQ(b.nominal, 29 + 97);
  EXPECT_EQ(b.data, 0);
}

// One MIT joint at 1 kHz on 1 Mbit/s: a command and a reply of 8 bytes per cycle, 270 us worst.
TEST(BusLoad, LoadIsTheCyclesBusTimeTimesTheRatePlusThePerSecondFrames) {
  const std::vector<PlannedFrame> frames = {{"command", {.len = 8}, 1.0, 0.0},
                                            {"reply", {.len = 8}, 1.0, 0.0},
                                            {"heartbeat", {.len = 1}, 0.0, 10.0}};
  const BusLoad l = bus_load(frames, {1e6, 1e6}, 1000.0);
  const double heartbeat_worst = (47 + 8 + (34 + 8 - 1) / 4) * 1e-6;  // 65 bits
  EXPECT_NEAR(l.cycle_time_worst_s, 270e-6 + heartbeat_worst / 100.0, 1e-15);
  EXPECT_NEAR(l.load_worst, 0.270 + 10.0 * heartbeat_worst, 1e-12);
  EXPECT_NEAR(l.load_nominal, 0.222 + 10.0 * 55e-6, 1e-12);
}

}  // namespace
