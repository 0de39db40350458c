#pragma once
// Shared by the CANopen / CiA 402 tests: tests/data/cia402_golden.json (frames captured from the
// Python canopen library by tests/data/cia402_gen_golden.py) and hex helpers.
#include <gtest/gtest.h>

#include <cstdint>
#include <fstream>
#include <nlohmann/json.hpp>
#include <span>
#include <string>
#include <vector>

#include "servoloop/can/frame.hpp"

namespace servoloop::test {

inline const nlohmann::json& cia402_golden() {
  static const nlohmann::json doc = [] {
    std::ifstream in(std::string(SERVOLOOP_TEST_DATA) + "/cia402_golden.json");
    EXPECT_TRUE(in.good()) << "tests/data/cia402_golden.json missing: run tests/data/cia402_gen_golden.py";
    return nlohmann::json::parse(in);
  }();
  return doc;
}

inline std::vector<std::uint8_t> unhex(const std::string& hex) {
  std::vector<std::uint8_t> out;
  for (std::size_t i = 0; i + 1 < hex.size(); i += 2) {
    out.push_back(static_cast<std::uint8_t>(std::stoul(hex.substr(i, 2), nullptr, 16)));
  }
  return out;
}

inline std::string tohex(std::span<const std::uint8_t> bytes) {
  static constexpr char kDigits[] = "0123456789abcdef";
  std::string s;
  for (const auto b : bytes) {
    s += kDigits[b >> 4];
    s += kDigits[b & 0xF];
  }
  return s;
}

/// A classic data frame (like Frame::classic, but without memcpy from the null data() of an
/// empty vector, which UBSan reports).
inline can::Frame frame_of(std::uint32_t id, std::span<const std::uint8_t> bytes) {
  can::Frame f;
  f.id = id;
  f.len = static_cast<std::uint8_t>(bytes.size() < 8 ? bytes.size() : 8);
  for (std::size_t i = 0; i < f.len; ++i) f.data[i] = bytes[i];
  return f;
}

/// A golden {"id", "data"} object as a classic frame.
inline can::Frame golden_frame(const nlohmann::json& j) {
  return frame_of(j.at("id").get<std::uint32_t>(), unhex(j.at("data").get<std::string>()));
}

}  // namespace servoloop::test
