// A long seeded random run through every frame decoder: 10^6 random frames of every shape a bus
// can deliver (standard/extended, RTR, classic/FD lengths, error frames), plus bit-flip, byte
// and length mutations of the MIT golden frames. Nothing may crash (ASan/UBSan run this binary:
// tools/run-tests.sh), and whatever a decoder accepts must be finite. The seed is fixed, so a
// failure reproduces; the run length and time are printed.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstdint>
#include <fstream>
#include <iostream>
#include <memory>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "servoloop/can/error_frame.hpp"
#include "servoloop/drivers/canopen_codec.hpp"
#include "servoloop/drivers/cia402_drive.hpp"
#include "servoloop/drivers/mit_codec.hpp"
#include "servoloop/drivers/mit_drive.hpp"
#include "servoloop/drivers/odrive_codec.hpp"
#include "servoloop/drivers/odrive_drive.hpp"

using namespace servoloop;

namespace {

constexpr std::uint64_t kSeed = 20261213;
constexpr std::size_t kRandomFrames = 1'000'000;
constexpr std::size_t kMutationsPerGolden = 2'000;

constexpr std::uint8_t kFdLengths[] = {0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64};

/// Frames as a bus can deliver them, ids biased towards the ranges the protocols use.
class FrameSource {
 public:
  explicit FrameSource(std::uint64_t seed) : rng_(seed) {}

  can::Frame next() {
    can::Frame f;
    const auto kind = pick(16);
    if (kind == 0) {  // an error frame
      f = can::make_error_frame(static_cast<std::uint32_t>(rng_()) & can::kErrClassMask);
      for (std::size_t i = 0; i < 8; ++i) f.data[i] = byte();
      f.len = static_cast<std::uint8_t>(pick(9));
      return f;
    }
    f.extended = kind == 1;
    f.id = f.extended ? static_cast<std::uint32_t>(rng_()) & can::kMaxExtendedId : small_id();
    f.fd = kind == 2 || kind == 3;
    f.brs = f.fd && pick(2) == 0;
    f.rtr = !f.fd && kind == 4;
    f.len = f.fd ? kFdLengths[pick(sizeof(kFdLengths))] : static_cast<std::uint8_t>(pick(9));
    for (std::size_t i = 0; i < f.len; ++i) f.data[i] = byte();
    return f;
  }

  std::uint64_t pick(std::uint64_t n) { return rng_() % n; }
  std::uint8_t byte() { return static_cast<std::uint8_t>(rng_()); }

 private:
  // Low ids (MIT nodes, ODrive node << 5 | cmd, CANopen function codes) and any standard id.
  std::uint32_t small_id() {
    return pick(2) == 0 ? static_cast<std::uint32_t>(pick(0x80)) : static_cast<std::uint32_t>(pick(can::kMaxStandardId + 1));
  }
  std::mt19937_64 rng_;
};

bool finite(const servoloop::JointState& s) {
  return std::isfinite(s.position_rad) && std::isfinite(s.velocity_rad_s) && std::isfinite(s.torque_nm) &&
         std::isfinite(s.temperature_c);
}

/// Every decoder, fed one frame; counts what was accepted; fails on a non-finite acceptance.
struct Decoders {
  drivers::mit::MitLimits limits = *drivers::mit::model_limits("AK80-9");
  std::vector<std::unique_ptr<drivers::Drive>> drives;
  std::uint64_t accepted = 0, rejected = 0, drive_feedback = 0, drive_malformed = 0, bad = 0;
  std::string first_bad;  // the first frame a drive accepted into a non-finite state

  static std::string describe(const drivers::Drive& d, const can::Frame& f) {
    std::ostringstream s;
    s << d.protocol() << " accepted id 0x" << std::hex << f.id << (f.rtr ? " rtr" : "") << std::dec << " len "
      << int{f.len} << " data" << std::hex;
    for (std::size_t i = 0; i < f.payload().size(); ++i) s << ' ' << int{f.data[i]};
    const auto& st = d.state();
    s << std::dec << " -> position " << st.position_rad << ", velocity " << st.velocity_rad_s << ", torque "
      << st.torque_nm << ", temperature " << st.temperature_c;
    return s.str();
  }

  Decoders() {
    drivers::MitDriveParams mit;
    mit.node_id = 1;
    mit.reply_can_id = drivers::kMitAnyReplyId;
    drives.push_back(std::make_unique<drivers::MitDrive>(mit));
    drivers::OdriveDriveParams od;
    od.node_id = 1;
    drives.push_back(std::make_unique<drivers::OdriveDrive>(od));
    drivers::Cia402DriveParams cia;
    cia.node_id = 1;
    drives.push_back(std::make_unique<drivers::Cia402Drive>(cia));
  }

  void count(bool ok) { ok ? ++accepted : ++rejected; }

  void feed(const can::Frame& f) {
    feed_mit(f);
    feed_error(f);
    count(drivers::odrive::decode(f).has_value());
    count(drivers::canopen::decode_nmt(f).has_value());
    count(drivers::canopen::decode_heartbeat(f).has_value());
    count(drivers::canopen::decode_emcy(f).has_value());
    count(drivers::canopen::decode_sdo_request(f.payload()).has_value());
    count(drivers::canopen::decode_sdo_response(f.payload()).has_value());
    (void)drivers::canopen::is_sync(f);
    for (auto& d : drives) {
      const drivers::FrameResult r = d->handle(f);
      if (r == drivers::FrameResult::kFeedback) {
        ++drive_feedback;
        if (!finite(d->state())) {
          ++bad;
          if (first_bad.empty()) first_bad = describe(*d, f);
        }
      } else if (r == drivers::FrameResult::kMalformed) {
        ++drive_malformed;
      }
    }
  }

  void feed_mit(const can::Frame& f) {
    const auto reply = drivers::mit::decode_reply(limits, f.payload());
    if (reply && !(std::isfinite(reply->position_rad) && std::isfinite(reply->velocity_rad_s) &&
                   std::isfinite(reply->torque_nm))) {
      ++bad;
    }
    count(reply.has_value());
    const auto cmd = drivers::mit::decode_command(limits, f.payload());
    if (cmd && !(std::isfinite(cmd->position_rad) && std::isfinite(cmd->torque_nm) &&
                 std::isfinite(cmd->kp_nm_per_rad) && std::isfinite(cmd->kd_nm_s_per_rad))) {
      ++bad;
    }
    count(cmd.has_value());
    count(drivers::mit::decode_special(f.payload()).has_value());
  }

  void feed_error(const can::Frame& f) {
    const auto e = can::decode_error_frame(f);
    count(e.has_value());
    if (e) {
      const can::BusHealth h = can::update_health({}, *e);
      if (static_cast<int>(h.state) > static_cast<int>(can::BusState::kDown)) ++bad;
    }
  }
};

std::vector<std::uint8_t> from_hex(const std::string& hex) {
  std::vector<std::uint8_t> out;
  for (std::size_t i = 0; i + 1 < hex.size(); i += 2) {
    out.push_back(static_cast<std::uint8_t>(std::stoul(hex.substr(i, 2), nullptr, 16)));
  }
  return out;
}

std::vector<std::vector<std::uint8_t>> golden_payloads() {
  std::ifstream in(std::string(SERVOLOOP_TEST_DATA) + "/mit_golden.json");
  const auto j = nlohmann::json::parse(in);
  std::vector<std::vector<std::uint8_t>> out;
  for (const char* key : {"commands", "replies", "encoded_replies"}) {
    for (const auto& e : j.at(key)) out.push_back(from_hex(e.at("bytes").get<std::string>()));
  }
  for (const auto& [name, hex] : j.at("special").items()) out.push_back(from_hex(hex.get<std::string>()));
  return out;
}

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

TEST(FuzzDecoders, MillionRandomFramesNeverCrashAndAcceptOnlyFiniteValues) {
  FrameSource src(kSeed);
  Decoders dec;
  const auto t0 = std::chrono::steady_clock::now();
  for (std::size_t i = 0; i < kRandomFrames; ++i) dec.feed(src.next());
  const double s = seconds_since(t0);
  std::cout << "[fuzz] " << kRandomFrames << " random frames (seed " << kSeed << ") through "
            << 9 + dec.drives.size() << " decoders in " << s << " s: " << dec.accepted << " accepted, "
            << dec.rejected << " rejected; drives: " << dec.drive_feedback << " feedback, "
            << dec.drive_malformed << " malformed\n";
  EXPECT_EQ(dec.bad, 0u) << dec.first_bad;
  EXPECT_GT(dec.accepted, 0u) << "the run must reach the decoders' accepting paths";
  EXPECT_GT(dec.drive_feedback, 0u);
  EXPECT_GT(dec.drive_malformed, 0u);
}

TEST(FuzzDecoders, MutatedGoldenFramesNeverCrashAndAcceptOnlyFiniteValues) {
  const auto golden = golden_payloads();
  ASSERT_GT(golden.size(), 20u);
  FrameSource src(kSeed + 1);
  Decoders dec;
  const auto t0 = std::chrono::steady_clock::now();
  std::size_t n = 0;
  for (const auto& bytes : golden) {
    for (std::size_t m = 0; m < kMutationsPerGolden; ++m, ++n) {
      can::Frame f = can::Frame::classic(static_cast<std::uint32_t>(src.pick(2)), bytes);  // MIT reply/command ids
      switch (src.pick(3)) {
        case 0:  // flip one to three bits
          for (std::uint64_t k = 0, flips = 1 + src.pick(3); k < flips && f.len > 0; ++k) {
            const std::uint64_t bit = src.pick(f.len * 8u);
            f.data[bit / 8] = static_cast<std::uint8_t>(f.data[bit / 8] ^ (1u << (bit % 8)));
          }
          break;
        case 1:  // replace a byte with an extreme or random value
          if (f.len > 0) {
            const std::uint8_t values[] = {0x00, 0xFF, 0x7F, 0x80, src.byte()};
            f.data[src.pick(f.len)] = values[src.pick(5)];
          }
          break;
        default:  // another length, the bytes beyond the original zero
          f.len = static_cast<std::uint8_t>(src.pick(9));
      }
      dec.feed(f);
    }
  }
  std::cout << "[fuzz] " << n << " mutations of " << golden.size() << " MIT golden frames in " << seconds_since(t0)
            << " s: " << dec.accepted << " accepted, " << dec.rejected << " rejected\n";
  EXPECT_EQ(dec.bad, 0u) << dec.first_bad;
  EXPECT_GT(dec.drive_feedback, 0u);
}

TEST(FuzzDecoders, LengthsPastTheBufferNeverReadPastIt) {
  // Frame::payload() clamps len; these are frames no bus delivers, built in memory.
  FrameSource src(kSeed + 2);
  Decoders dec;
  for (int i = 0; i < 20'000; ++i) {
    can::Frame f = src.next();
    f.len = static_cast<std::uint8_t>(65 + src.pick(191));
    dec.feed_mit(f);
    dec.feed_error(f);
  }
  EXPECT_EQ(dec.bad, 0u);
}

}  // namespace
