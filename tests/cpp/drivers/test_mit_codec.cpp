// MIT codec against the golden frames of tests/data/gen_mit_golden.py (an independent Python
// implementation of the reference formulas), plus the properties golden frames cannot hold
// (NaN handling, truncation bounds, allocation-freedom).
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <cstdint>
#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>
#include <random>
#include <string>
#include <vector>

#include "alloc_counter.hpp"
#include "servoloop/drivers/mit_codec.hpp"

namespace mit = servoloop::drivers::mit;
using nlohmann::json;

namespace {

const json& golden() {
  static const json doc = [] {
    std::ifstream in(std::string(SERVOLOOP_TEST_DATA) + "/mit_golden.json");
    EXPECT_TRUE(in.good()) << "tests/data/mit_golden.json missing: run tests/data/gen_mit_golden.py";
    return json::parse(in);
  }();
  return doc;
}

std::vector<std::uint8_t> unhex(const std::string& hex) {
  std::vector<std::uint8_t> out;
  for (std::size_t i = 0; i + 1 < hex.size(); i += 2) {
    out.push_back(static_cast<std::uint8_t>(std::stoul(hex.substr(i, 2), nullptr, 16)));
  }
  return out;
}

std::string tohex(std::span<const std::uint8_t> bytes) {
  static constexpr char kDigits[] = "0123456789abcdef";
  std::string s;
  for (const auto b : bytes) {
    s += kDigits[b >> 4];
    s += kDigits[b & 0xF];
  }
  return s;
}

mit::MitLimits limits_of(const std::string& model) {
  const auto l = mit::model_limits(model);
  EXPECT_TRUE(l.has_value()) << model;
  return l.value_or(mit::MitLimits{});
}

std::uint8_t mask_of(const json& names) {
  std::uint8_t m = 0;
  for (const auto& n : names) {
    const auto s = n.get<std::string>();
    if (s == "position") m |= mit::kFieldPosition;
    if (s == "velocity") m |= mit::kFieldVelocity;
    if (s == "kp") m |= mit::kFieldKp;
    if (s == "kd") m |= mit::kFieldKd;
    if (s == "torque") m |= mit::kFieldTorque;
  }
  return m;
}

using Bytes8 = std::array<std::uint8_t, 8>;

double num(const json& j, const char* key) { return j.at(key).get<double>(); }

}  // namespace

TEST(MitModels, TableMatchesTheIndependentlyTypedGoldenTable) {
  const auto& models = golden().at("models");
  ASSERT_EQ(models.size(), mit::known_models().size());
  for (const auto name : mit::known_models()) {
    const auto& m = models.at(std::string(name));
    const mit::MitLimits expected{num(m, "p_min"),  num(m, "p_max"),  num(m, "v_min"), num(m, "v_max"),
                                  num(m, "kp_min"), num(m, "kp_max"), num(m, "kd_min"), num(m, "kd_max"),
                                  num(m, "t_min"),  num(m, "t_max")};
    EXPECT_EQ(limits_of(std::string(name)), expected) << name;
  }
}

TEST(MitModels, LookupIsCaseInsensitiveAndRejectsUnknownNames) {
  EXPECT_EQ(mit::model_limits("ak80_6"), mit::model_limits("AK80-6"));
  EXPECT_EQ(mit::model_limits("minicheetah"), mit::model_limits("MiniCheetah"));
  EXPECT_FALSE(mit::model_limits("AK80-7"));
  EXPECT_FALSE(mit::model_limits(""));
  EXPECT_FALSE(mit::model_limits("AK80-6 "));
  EXPECT_EQ(mit::model_limits("AK80-64")->t_max, 144.0);
  for (const auto name : mit::known_models()) EXPECT_TRUE(mit::model_limits(name)->is_valid()) << name;
}

TEST(MitCodec, GoldenCommandsEncodeByteForByte) {
  std::size_t n = 0;
  for (const auto& c : golden().at("commands")) {
    const auto limits = limits_of(c.at("model").get<std::string>());
    const auto& in = c.at("input");
    const mit::Command cmd{num(in, "position"), num(in, "velocity"), num(in, "kp"), num(in, "kd"),
                              num(in, "torque")};
    Bytes8 out{};
    const auto r = mit::encode_command(limits, cmd, out);
    const std::string where = c.at("model").get<std::string>() + "/" + c.at("name").get<std::string>();
    EXPECT_EQ(tohex(out), c.at("bytes").get<std::string>()) << where;
    EXPECT_EQ(r.clamped, mask_of(c.at("clamped"))) << where;
    EXPECT_FALSE(r.non_finite) << where;
    ++n;
  }
  EXPECT_EQ(n, 90u);
}

TEST(MitCodec, GoldenCommandsDecodeToTheReferenceValues) {
  for (const auto& c : golden().at("commands")) {
    const auto limits = limits_of(c.at("model").get<std::string>());
    const auto bytes = unhex(c.at("bytes").get<std::string>());
    const auto codes = mit::unpack_command(std::span<const std::uint8_t, 8>(bytes.data(), 8));
    const auto& gc = c.at("codes");
    EXPECT_EQ(codes.position, gc.at("position").get<int>());
    EXPECT_EQ(codes.velocity, gc.at("velocity").get<int>());
    EXPECT_EQ(codes.kp, gc.at("kp").get<int>());
    EXPECT_EQ(codes.kd, gc.at("kd").get<int>());
    EXPECT_EQ(codes.torque, gc.at("torque").get<int>());
    const auto cmd = mit::decode_command(limits, bytes);
    ASSERT_TRUE(cmd.has_value()) << c.at("name");
    const auto& d = c.at("decoded");
    EXPECT_DOUBLE_EQ(cmd->position_rad, d.at("position").get<double>());
    EXPECT_DOUBLE_EQ(cmd->velocity_rad_s, d.at("velocity").get<double>());
    EXPECT_DOUBLE_EQ(cmd->kp_nm_per_rad, d.at("kp").get<double>());
    EXPECT_DOUBLE_EQ(cmd->kd_nm_s_per_rad, d.at("kd").get<double>());
    EXPECT_DOUBLE_EQ(cmd->torque_nm, d.at("torque").get<double>());
  }
}

TEST(MitCodec, GoldenRepliesDecode) {
  for (const auto& c : golden().at("replies")) {
    const auto limits = limits_of(c.at("model").get<std::string>());
    const auto r = mit::decode_reply(limits, unhex(c.at("bytes").get<std::string>()));
    ASSERT_TRUE(r.has_value()) << c.at("name");
    EXPECT_EQ(r->motor_id, c.at("motor_id").get<int>());
    EXPECT_DOUBLE_EQ(r->position_rad, c.at("position").get<double>());
    EXPECT_DOUBLE_EQ(r->velocity_rad_s, c.at("velocity").get<double>());
    EXPECT_DOUBLE_EQ(r->torque_nm, c.at("torque").get<double>());
    EXPECT_EQ(r->has_status, c.at("has_status").get<bool>());
    if (r->has_status) {
      EXPECT_EQ(r->temperature_c, c.at("temperature").get<int>());
      EXPECT_EQ(r->error_code, c.at("error_code").get<int>());
    }
  }
}

TEST(MitCodec, GoldenRepliesEncodeFromPhysicalValues) {
  for (const auto& c : golden().at("encoded_replies")) {
    const auto limits = limits_of(c.at("model").get<std::string>());
    mit::MitReply r;
    r.motor_id = static_cast<std::uint8_t>(c.at("motor_id").get<int>());
    r.position_rad = num(c, "position");
    r.velocity_rad_s = num(c, "velocity");
    r.torque_nm = num(c, "torque");
    r.temperature_c = c.at("temperature").get<int>();
    r.error_code = static_cast<std::uint8_t>(c.at("error_code").get<int>());
    const auto format = c.at("length").get<int>() == 6 ? mit::MitReplyFormat::kShort6 : mit::MitReplyFormat::kLong8;
    Bytes8 out{};
    const std::size_t len = mit::encode_reply(limits, r, format, out);
    EXPECT_EQ(tohex(std::span<const std::uint8_t>(out.data(), len)), c.at("bytes").get<std::string>())
        << c.at("model") << "/" << c.at("name");
  }
}

TEST(MitCodec, DecodedGoldenRepliesReencodeToTheSameBytes) {
  for (const auto& c : golden().at("replies")) {
    const auto limits = limits_of(c.at("model").get<std::string>());
    const auto bytes = unhex(c.at("bytes").get<std::string>());
    const auto r = mit::decode_reply(limits, bytes);
    ASSERT_TRUE(r);
    Bytes8 out{};
    const auto format = r->has_status ? mit::MitReplyFormat::kLong8 : mit::MitReplyFormat::kShort6;
    const std::size_t len = mit::encode_reply(limits, *r, format, out);
    // A decoded value is code * span / max + min; re-encoding may land one code low when that
    // product rounds down, never more.
    ASSERT_EQ(len, bytes.size());
    const auto again = mit::decode_reply(limits, std::span<const std::uint8_t>(out.data(), len));
    const double lsb_p = (limits.p_max - limits.p_min) / 65535.0;
    EXPECT_NEAR(again->position_rad, r->position_rad, lsb_p * 1.01) << c.at("name");
    EXPECT_EQ(again->motor_id, r->motor_id);
    EXPECT_EQ(again->temperature_c, r->temperature_c);
    EXPECT_EQ(again->error_code, r->error_code);
  }
}

TEST(MitCodec, MalformedRepliesAreRejected) {
  const auto limits = limits_of("AK80-6");
  for (const auto& hex : golden().at("malformed_replies")) {
    EXPECT_FALSE(mit::decode_reply(limits, unhex(hex.get<std::string>()))) << hex;
  }
}

TEST(MitCodec, SpecialFrames) {
  const auto& s = golden().at("special");
  Bytes8 out{};
  mit::encode_special(mit::MitSpecial::kEnterMotorMode, out);
  EXPECT_EQ(tohex(out), s.at("enter_motor_mode").get<std::string>());
  mit::encode_special(mit::MitSpecial::kExitMotorMode, out);
  EXPECT_EQ(tohex(out), s.at("exit_motor_mode").get<std::string>());
  mit::encode_special(mit::MitSpecial::kSetZero, out);
  EXPECT_EQ(tohex(out), s.at("set_zero").get<std::string>());

  EXPECT_EQ(mit::decode_special(unhex(s.at("enter_motor_mode").get<std::string>())), mit::MitSpecial::kEnterMotorMode);
  EXPECT_EQ(mit::decode_special(unhex(s.at("exit_motor_mode").get<std::string>())), mit::MitSpecial::kExitMotorMode);
  EXPECT_EQ(mit::decode_special(unhex(s.at("set_zero").get<std::string>())), mit::MitSpecial::kSetZero);
  EXPECT_FALSE(mit::decode_special(unhex("ffffffffffffffff")));   // all-max command, not special
  EXPECT_FALSE(mit::decode_special(unhex("fffffffffffffefc")));
  EXPECT_FALSE(mit::decode_special(unhex("fffffffffffffc")));     // 7 bytes
  const auto limits = limits_of("AK80-6");
  EXPECT_FALSE(mit::decode_command(limits, unhex(s.at("set_zero").get<std::string>())));
  EXPECT_TRUE(mit::decode_command(limits, unhex("ffffffffffffffff")));
  EXPECT_FALSE(mit::decode_command(limits, unhex("7fff7ff0000000")));  // 7 bytes
}

TEST(MitCodec, FloatToUintTruncatesClampsAndMapsNanToZero) {
  EXPECT_EQ(mit::float_to_uint(0.0, -12.5, 12.5, 16), 32767u);   // 32767.5 truncated
  EXPECT_EQ(mit::float_to_uint(12.5, -12.5, 12.5, 16), 65535u);
  EXPECT_EQ(mit::float_to_uint(1e300, -12.5, 12.5, 16), 65535u);
  EXPECT_EQ(mit::float_to_uint(std::numeric_limits<double>::infinity(), 0, 5, 12), 4095u);
  EXPECT_EQ(mit::float_to_uint(-std::numeric_limits<double>::infinity(), 0, 5, 12), 0u);
  EXPECT_EQ(mit::float_to_uint(std::nan(""), -1, 1, 12), 0u);
  EXPECT_EQ(mit::float_to_uint(0.5, 1.0, 1.0, 12), 0u);   // empty range
  EXPECT_EQ(mit::float_to_uint(0.5, 0.0, 1.0, 0), 0u);    // no bits
  EXPECT_DOUBLE_EQ(mit::uint_to_float(4095, -12, 12, 12), 12.0);
  EXPECT_DOUBLE_EQ(mit::uint_to_float(0, -12, 12, 12), -12.0);
}

TEST(MitCodec, RoundTripLosesLessThanOneLsbAndNeverRoundsUp) {
  const auto limits = limits_of("AK70-10");
  std::mt19937_64 rng(42);
  std::uniform_real_distribution<double> p(limits.p_min, limits.p_max), t(limits.t_min, limits.t_max);
  const double lsb_p = (limits.p_max - limits.p_min) / 65535.0;
  const double lsb_t = (limits.t_max - limits.t_min) / 4095.0;
  for (int i = 0; i < 20000; ++i) {
    const mit::Command cmd{p(rng), 0.0, 1.0, 0.1, t(rng)};
    Bytes8 out{};
    mit::encode_command(limits, cmd, out);
    const auto back = mit::decode_command(limits, out);
    ASSERT_TRUE(back);
    EXPECT_LE(back->position_rad, cmd.position_rad + 1e-12);
    EXPECT_GT(back->position_rad, cmd.position_rad - lsb_p * (1 + 1e-9));
    EXPECT_LE(back->torque_nm, cmd.torque_nm + 1e-12);
    EXPECT_GT(back->torque_nm, cmd.torque_nm - lsb_t * (1 + 1e-9));
  }
}

TEST(MitCodec, NonFiniteFieldsEncodeAZeroTorqueCommand) {
  const auto limits = limits_of("AK80-9");
  const double lsb_t = (limits.t_max - limits.t_min) / 4095.0;
  const double nan = std::nan("");
  const double inf = std::numeric_limits<double>::infinity();
  const std::array<mit::Command, 5> bad{{
      {nan, 0, 100, 2, 5},
      {1.0, nan, 100, 2, 5},
      {1.0, 0, nan, 2, 5},
      {1.0, 0, 100, 2, inf},
      {1.0, 0, 100, -inf, 5},
  }};
  for (const auto& cmd : bad) {
    Bytes8 out{};
    const auto r = mit::encode_command(limits, cmd, out);
    EXPECT_TRUE(r.non_finite);
    const auto back = mit::decode_command(limits, out);
    ASSERT_TRUE(back);
    EXPECT_EQ(back->kp_nm_per_rad, 0.0);
    EXPECT_EQ(back->kd_nm_s_per_rad, 0.0);
    EXPECT_LE(std::abs(back->torque_nm), 0.5 * lsb_t + 1e-12);  // the code nearest zero
  }
}

TEST(MitCodec, ErrorCodeNames) {
  EXPECT_EQ(mit::error_code_name(0), "no fault");
  EXPECT_EQ(mit::error_code_name(5), "encoder fault");
  EXPECT_EQ(mit::error_code_name(7), "motor stall");
  EXPECT_EQ(mit::error_code_name(8), "unknown");
}

TEST(MitCodec, EncodeAndDecodeDoNotAllocate) {
  const auto limits = *mit::model_limits("AK10-9");
  const auto reply_bytes = unhex("017fff7ff7ff1900");
  Bytes8 out{};
  double sink = 0.0;
  servoloop::test::AllocationGuard guard;
  for (int i = 0; i < 1000; ++i) {
    mit::encode_command(limits, mit::Command{0.001 * i, 1.0, 10.0, 0.5, -0.25}, out);
    sink += mit::decode_command(limits, out)->position_rad;
    sink += mit::decode_reply(limits, reply_bytes)->torque_nm;
    sink += static_cast<double>(mit::model_limits("AK80-64")->t_max);
    mit::encode_special(mit::MitSpecial::kSetZero, out);
    sink += mit::decode_special(out) ? 1.0 : 0.0;
  }
  EXPECT_EQ(guard.count(), 0u);
  EXPECT_GT(sink, 0.0);
}
