#include "servoloop/core/parse_number.hpp"

#include <gtest/gtest.h>

using servoloop::IntegerSyntax;
using servoloop::parse_double;
using servoloop::parse_integer;

TEST(ParseNumber, DoubleIsAllOfTheTextAndFinite) {
  EXPECT_EQ(parse_double("1.5"), 1.5);
  EXPECT_EQ(parse_double("-2e-3"), -2e-3);
  EXPECT_EQ(parse_double("7"), 7.0);
  for (const char* bad : {"", " 1", "1 ", "1.5x", "+1", "inf", "-inf", "nan", "1e999", "0x10", ","}) {
    EXPECT_FALSE(parse_double(bad).has_value()) << bad;
  }
}

TEST(ParseNumber, IntegerIsDecimalUnlessHexIsAsked) {
  EXPECT_EQ(parse_integer("42"), 42);
  EXPECT_EQ(parse_integer("-7"), -7);
  EXPECT_FALSE(parse_integer("0x10").has_value());
  EXPECT_EQ(parse_integer("0x10", IntegerSyntax::kDecimalOrHex), 16);
  EXPECT_EQ(parse_integer("0X7ff", IntegerSyntax::kDecimalOrHex), 0x7FF);
  EXPECT_EQ(parse_integer("10", IntegerSyntax::kDecimalOrHex), 10);
  for (const char* bad : {"", " 1", "1 ", "+1", "1.0", "12x", "99999999999999999999"}) {
    EXPECT_FALSE(parse_integer(bad).has_value()) << bad;
    EXPECT_FALSE(parse_integer(bad, IntegerSyntax::kDecimalOrHex).has_value()) << bad;
  }
  EXPECT_FALSE(parse_integer("0x", IntegerSyntax::kDecimalOrHex).has_value());
  EXPECT_FALSE(parse_integer("0xg", IntegerSyntax::kDecimalOrHex).has_value());
}
