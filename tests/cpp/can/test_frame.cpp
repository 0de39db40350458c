// Frame and Filter: what the bus accepts as a frame, and which frames a filter passes.
#include <gtest/gtest.h>

#include <array>
#include <cstdint>

#include "servoloop/can/bus.hpp"
#include "servoloop/can/frame.hpp"

namespace servoloop::can {
namespace {

constexpr std::array<std::uint8_t, 64> kBytes = [] {
  std::array<std::uint8_t, 64> a{};
  for (std::size_t i = 0; i < a.size(); ++i) a[i] = static_cast<std::uint8_t>(i + 1);
  return a;
}();

TEST(Frame, IdentifierWidthDependsOnFormat) {
  Frame f;
  f.id = kMaxStandardId;
  EXPECT_TRUE(f.is_valid());
  f.id = kMaxStandardId + 1;
  EXPECT_FALSE(f.is_valid()) << "0x800 needs an extended id";
  f.extended = true;
  EXPECT_TRUE(f.is_valid());
  f.id = kMaxExtendedId;
  EXPECT_TRUE(f.is_valid());
  f.id = kMaxExtendedId + 1;
  EXPECT_FALSE(f.is_valid());
}

TEST(Frame, ClassicLengthAtMostEight) {
  Frame f;
  for (std::uint8_t n = 0; n <= 8; ++n) {
    f.len = n;
    EXPECT_TRUE(f.is_valid()) << int{n};
  }
  f.len = 9;
  EXPECT_FALSE(f.is_valid());
}

TEST(Frame, FdLengthsAreTheDlcSteps) {
  Frame f;
  f.fd = true;
  int valid = 0;
  for (int n = 0; n <= 255; ++n) {
    f.len = static_cast<std::uint8_t>(n);
    if (f.is_valid()) ++valid;
  }
  EXPECT_EQ(valid, 16);  // 0..8, 12, 16, 20, 24, 32, 48, 64
  for (int n : {12, 16, 20, 24, 32, 48, 64}) {
    f.len = static_cast<std::uint8_t>(n);
    EXPECT_TRUE(f.is_valid()) << n;
  }
  for (int n : {9, 10, 11, 13, 33, 63, 65}) {
    f.len = static_cast<std::uint8_t>(n);
    EXPECT_FALSE(f.is_valid()) << n;
  }
}

TEST(Frame, FlagsOnlyWhereTheyExist) {
  Frame f;
  f.rtr = true;
  f.len = 8;
  EXPECT_TRUE(f.is_valid()) << "classic RTR";
  f.fd = true;
  EXPECT_FALSE(f.is_valid()) << "CAN FD has no remote frames";
  Frame c;
  c.brs = true;
  EXPECT_FALSE(c.is_valid()) << "BRS on a classic frame";
  c.brs = false;
  c.esi = true;
  EXPECT_FALSE(c.is_valid()) << "ESI on a classic frame";
}

TEST(Frame, FactoriesCopyAndClamp) {
  const Frame c = Frame::classic(0x123, kBytes);  // 64 bytes offered, 8 kept
  EXPECT_EQ(c.len, 8);
  EXPECT_TRUE(c.is_valid());
  EXPECT_EQ(c.data[7], 8);
  EXPECT_EQ(c.data[8], 0);
  const Frame d = Frame::canfd(0x1ABCDEF0, std::span(kBytes).first(12), true, true);
  EXPECT_TRUE(d.fd && d.brs && d.extended);
  EXPECT_EQ(d.len, 12);
  EXPECT_TRUE(d.is_valid());
  EXPECT_FALSE(Frame::canfd(1, std::span(kBytes).first(13)).is_valid());
}

TEST(Frame, EqualityIsWhatTravels) {
  Frame a = Frame::classic(0x10, std::span(kBytes).first(3));
  Frame b = a;
  b.timestamp_ns = 12345;
  EXPECT_EQ(a, b) << "timestamps are not part of the frame";
  b.data[5] = 0xEE;  // beyond len
  EXPECT_EQ(a, b);
  b.data[2] = 0xEE;
  EXPECT_NE(a, b);
  Frame r1, r2;
  r1.rtr = r2.rtr = true;
  r1.len = r2.len = 4;
  r2.data[0] = 9;  // an RTR frame carries no data
  EXPECT_EQ(r1, r2);
  r2.extended = true;
  EXPECT_NE(r1, r2);
}

TEST(Frame, BadLengthNeverReadsPastTheBuffer) {
  Frame a;
  a.len = 200;
  EXPECT_FALSE(a.is_valid());
  EXPECT_EQ(a.payload().size(), kMaxFdData);
  Frame b = a;
  EXPECT_EQ(a, b);
}

TEST(Filter, StandardFilterIgnoresExtendedFrames) {
  const Filter f{0x100, 0x7F0, false};
  Frame s;
  s.id = 0x105;
  EXPECT_TRUE(f.matches(s));
  s.id = 0x205;
  EXPECT_FALSE(f.matches(s));
  Frame e;
  e.extended = true;
  e.id = 0x105;
  EXPECT_FALSE(f.matches(e));
  EXPECT_TRUE((Filter{0x105, 0x7FF, true}).matches(e));
}

TEST(Filter, MaskBeyondTheIdWidthIsIgnored) {
  const Filter f{0x123, 0xFFFFFFFF, false};
  EXPECT_EQ(f.id_mask(), 0x7FFu);
  Frame s;
  s.id = 0x123;
  EXPECT_TRUE(f.matches(s));
  s.rtr = true;
  EXPECT_TRUE(f.matches(s)) << "RTR frames pass like data frames";
}

TEST(Filter, ListSemantics) {
  Frame s;
  s.id = 0x42;
  EXPECT_TRUE(passes_filters({}, s)) << "no filters: everything passes";
  const std::array<Filter, 2> two{Filter{0x10, 0x7FF}, Filter{0x40, 0x7F0}};
  EXPECT_TRUE(passes_filters(two, s));
  s.id = 0x50;
  EXPECT_FALSE(passes_filters(two, s));
  EXPECT_FALSE((Filter{0x800, 0x7FF, false}).is_valid());
  EXPECT_TRUE((Filter{0x800, 0x7FF, true}).is_valid());
}

}  // namespace
}  // namespace servoloop::can
