// CANopen codecs against frames the Python canopen library produced (tests/data/cia402_golden.json,
// see tests/data/cia402_gen_golden.py): every golden frame decodes to what canopen meant and
// re-encodes to the same bytes; our request builders produce canopen's client bytes; plus what
// golden frames cannot show (malformed input, truncation, allocation-freedom).
#include <gtest/gtest.h>

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "alloc_counter.hpp"
#include "servoloop/drivers/canopen_codec.hpp"
#include "test_cia402_golden.hpp"

namespace co = servoloop::drivers::canopen;
using servoloop::can::Frame;
using servoloop::test::cia402_golden;
using servoloop::test::golden_frame;
using servoloop::test::tohex;
using servoloop::test::unhex;

namespace {

std::uint8_t node() { return cia402_golden().at("node_id").get<std::uint8_t>(); }

std::string encoded(const co::SdoMessage& m) {
  std::array<std::uint8_t, 8> b{};
  co::encode_sdo(m, b);
  return tohex(b);
}

bool is_request(const Frame& f) { return f.id == co::kSdoRequestBase + node(); }

const nlohmann::json& sdo_case(const std::string& name) {
  for (const auto& c : cia402_golden().at("sdo")) {
    if (c.at("name") == name) return c;
  }
  ADD_FAILURE() << "no golden SDO case " << name;
  static const nlohmann::json empty = nlohmann::json::object();
  return empty;
}

}  // namespace

TEST(CanopenSdo, EveryGoldenFrameDecodesAndReencodesToTheSameBytes) {
  std::size_t frames = 0;
  for (const auto& c : cia402_golden().at("sdo")) {
    for (const auto& j : c.at("frames")) {
      const Frame f = golden_frame(j);
      const auto m = is_request(f) ? co::decode_sdo_request(f.payload()) : co::decode_sdo_response(f.payload());
      ASSERT_TRUE(m.has_value()) << c.at("name") << " " << j;
      EXPECT_EQ(encoded(*m), j.at("data").get<std::string>()) << c.at("name");
      ++frames;
    }
  }
  EXPECT_GE(frames, 40u);
}

TEST(CanopenSdo, UploadsReassembleToWhatCanopenRead) {
  for (const char* name : {"upload_expedited_u32", "upload_expedited_u16", "upload_expedited_i8",
                           "upload_segmented_device_name", "upload_segmented_label"}) {
    const auto& c = sdo_case(name);
    std::vector<std::uint8_t> data;
    for (const auto& j : c.at("frames")) {
      const Frame f = golden_frame(j);
      if (is_request(f)) continue;
      const auto m = co::decode_sdo_response(f.payload());
      ASSERT_TRUE(m.has_value());
      if (m->kind == co::SdoKind::kInitiateUploadResponse) {
        EXPECT_EQ(m->index, c.at("index").get<std::uint16_t>());
        EXPECT_EQ(m->subindex, c.at("subindex").get<std::uint8_t>());
      }
      const auto p = m->payload();
      data.insert(data.end(), p.begin(), p.end());
    }
    EXPECT_EQ(tohex(data), c.at("result").get<std::string>()) << name;
  }
}

TEST(CanopenSdo, OurRequestsAreCanopensClientBytes) {
  const auto& up = sdo_case("upload_expedited_u32");
  EXPECT_EQ(encoded(co::sdo_upload_request(0x1000, 0)), up.at("frames")[0].at("data").get<std::string>());

  const auto& down = sdo_case("download_expedited_u16");
  const std::array<std::uint8_t, 2> hb{250, 0};
  EXPECT_EQ(encoded(co::sdo_download_request(0x1017, 0, hb)), down.at("frames")[0].at("data").get<std::string>());

  // Segmented download: initiate with the size, then 7-byte segments with alternating toggles.
  const auto& seg = sdo_case("download_segmented_label");
  const auto label = unhex(seg.at("value").get<std::string>());
  std::vector<std::string> ours{encoded(co::sdo_download_request(0x2001, 0, label))};
  bool toggle = false;
  for (std::size_t at = 0; at < label.size(); at += 7) {
    const std::size_t n = std::min<std::size_t>(7, label.size() - at);
    ours.push_back(encoded(co::sdo_segment(co::SdoKind::kDownloadSegment, toggle, at + n == label.size(),
                                           std::span<const std::uint8_t>(label).subspan(at, n))));
    toggle = !toggle;
  }
  std::vector<std::string> theirs;
  for (const auto& j : seg.at("frames")) {
    if (is_request(golden_frame(j))) theirs.push_back(j.at("data").get<std::string>());
  }
  EXPECT_EQ(ours, theirs);

  // Segment requests of an upload.
  const auto& useg = sdo_case("upload_segmented_device_name");
  co::SdoMessage req;
  req.kind = co::SdoKind::kUploadSegment;
  EXPECT_EQ(encoded(req), useg.at("frames")[2].at("data").get<std::string>());
  req.toggle = true;
  EXPECT_EQ(encoded(req), useg.at("frames")[4].at("data").get<std::string>());
}

TEST(CanopenSdo, AbortsCarryTheStandardCodesWithText) {
  for (const char* name : {"abort_no_object", "abort_no_subindex", "abort_read_only", "abort_length"}) {
    const auto& c = sdo_case(name);
    const Frame f = golden_frame(c.at("frames").back());
    const auto m = co::decode_sdo_response(f.payload());
    ASSERT_TRUE(m.has_value());
    ASSERT_EQ(m->kind, co::SdoKind::kAbort);
    EXPECT_EQ(m->abort_code, c.at("abort_code").get<std::uint32_t>()) << name;
    EXPECT_EQ(m->index, c.at("index").get<std::uint16_t>());
    EXPECT_EQ(m->subindex, c.at("subindex").get<std::uint8_t>());
    EXPECT_NE(co::sdo_abort_text(m->abort_code), "Unknown abort code");
    EXPECT_EQ(encoded(co::sdo_abort(m->index, m->subindex, m->abort_code)), c.at("frames").back().at("data"));
  }
  EXPECT_EQ(co::sdo_abort_text(co::kAbortNoObject), "Object does not exist in the object dictionary");
  EXPECT_EQ(co::sdo_abort_text(co::kAbortReadOnly), "Attempt to write a read only object");
  EXPECT_EQ(co::sdo_abort_text(co::kAbortTimeout), "SDO protocol timed out");
  EXPECT_EQ(co::sdo_abort_text(co::kAbortToggleBit), "Toggle bit not alternated");
  EXPECT_EQ(co::sdo_abort_text(0x12345678), "Unknown abort code");
}

TEST(CanopenSdo, AbortTableHoldsEveryCodeCanopenKnows) {
  const auto table = co::sdo_abort_table();
  for (const auto& code : cia402_golden().at("abort_codes")) {
    const auto c = code.get<std::uint32_t>();
    EXPECT_NE(co::sdo_abort_text(c), "Unknown abort code") << std::hex << c;
  }
  for (std::size_t i = 1; i < table.size(); ++i) EXPECT_LT(table[i - 1].first, table[i].first);  // binary search
}

TEST(CanopenSdo, MalformedFramesDecodeToNothing) {
  for (const auto& hex : cia402_golden().at("malformed").at("sdo")) {
    const auto b = unhex(hex.get<std::string>());
    EXPECT_FALSE(co::decode_sdo_request(b).has_value()) << hex;
    EXPECT_FALSE(co::decode_sdo_response(b).has_value()) << hex;
  }
  // A segment claiming more unused bytes than it has is clamped, never read past the frame.
  const std::array<std::uint8_t, 8> seg{0x0F, 1, 2, 3, 4, 5, 6, 7};  // n = 7: no data, last
  const auto m = co::decode_sdo_request(seg);
  ASSERT_TRUE(m.has_value());
  EXPECT_EQ(m->data_len, 0u);
  EXPECT_TRUE(m->last);
}

TEST(CanopenNmt, CommandsMatchCanopen) {
  const std::pair<const char*, co::NmtCommand> names[] = {
      {"OPERATIONAL", co::NmtCommand::kStart},
      {"STOPPED", co::NmtCommand::kStop},
      {"PRE-OPERATIONAL", co::NmtCommand::kEnterPreOperational},
      {"RESET", co::NmtCommand::kResetNode},
      {"RESET COMMUNICATION", co::NmtCommand::kResetCommunication}};
  std::size_t checked = 0;
  for (const auto& c : cia402_golden().at("nmt")) {
    co::NmtCommand command{};
    for (const auto& [n, cmd] : names) {
      if (c.at("name") == n) command = cmd;
    }
    const auto target = c.at("node").get<std::uint8_t>();
    Frame f;
    co::encode_nmt(command, target, f);
    EXPECT_EQ(f, golden_frame(c.at("frames")[0])) << c;
    const auto m = co::decode_nmt(golden_frame(c.at("frames")[0]));
    ASSERT_TRUE(m.has_value());
    EXPECT_EQ(m->command, command);
    EXPECT_EQ(m->node, target);
    ++checked;
  }
  EXPECT_EQ(checked, 10u);
  EXPECT_FALSE(co::decode_nmt(Frame::classic(0, std::array<std::uint8_t, 2>{0x03, 5})));  // unknown command
  EXPECT_FALSE(co::decode_nmt(Frame::classic(0, std::array<std::uint8_t, 2>{0x01, 200})));  // node > 127
  EXPECT_FALSE(co::decode_nmt(Frame::classic(0, std::array<std::uint8_t, 1>{0x01})));
}

TEST(CanopenNmt, HeartbeatsDecodeToTheirStates) {
  for (const auto& h : cia402_golden().at("heartbeats")) {
    const auto hb = co::decode_heartbeat(golden_frame(h));
    ASSERT_TRUE(hb.has_value()) << h;
    EXPECT_EQ(static_cast<int>(hb->state), h.at("state").get<int>());
    EXPECT_EQ(hb->node, node());
    Frame f;
    co::encode_heartbeat(node(), hb->state, f);
    EXPECT_EQ(f, golden_frame(h));
  }
  for (const auto& hex : cia402_golden().at("malformed").at("heartbeat")) {
    EXPECT_FALSE(co::decode_heartbeat(servoloop::test::frame_of(0x705, unhex(hex.get<std::string>())))) << hex;
  }
  EXPECT_FALSE(co::decode_heartbeat(Frame::classic(0x700, std::array<std::uint8_t, 1>{5})));  // node 0
  EXPECT_EQ(co::nmt_state_name(co::NmtState::kPreOperational), "pre-operational");
}

TEST(CanopenSync, OursIsCanopensAndCountersAreRecognised) {
  Frame f;
  co::encode_sync(f);
  for (const auto& c : cia402_golden().at("sync")) {
    const Frame g = golden_frame(c.at("frames")[0]);
    EXPECT_TRUE(co::is_sync(g)) << c;
    if (c.at("counter").is_null()) {
      EXPECT_EQ(f, g);
    }
  }
  EXPECT_FALSE(co::is_sync(Frame::classic(0x080, std::array<std::uint8_t, 1>{0})));    // counter 0 is invalid
  EXPECT_FALSE(co::is_sync(Frame::classic(0x080, std::array<std::uint8_t, 2>{1, 2})));
  EXPECT_FALSE(co::is_sync(servoloop::test::frame_of(0x081, {})));
}

TEST(CanopenEmcy, GoldenEmergenciesDecodeAndReencode) {
  for (const auto& c : cia402_golden().at("emcy")) {
    const Frame g = golden_frame(c.at("frames")[0]);
    const auto e = co::decode_emcy(g);
    ASSERT_TRUE(e.has_value());
    EXPECT_EQ(e->node, node());
    EXPECT_EQ(e->error_code, c.at("code").get<std::uint16_t>());
    EXPECT_EQ(e->error_register, c.at("register").get<std::uint8_t>());
    EXPECT_EQ(tohex(e->vendor), c.at("vendor").get<std::string>());
    Frame f;
    co::encode_emcy(*e, f);
    EXPECT_EQ(f, g);
  }
  for (const auto& hex : cia402_golden().at("malformed").at("emcy")) {
    EXPECT_FALSE(co::decode_emcy(servoloop::test::frame_of(0x085, unhex(hex.get<std::string>()))));
  }
}

TEST(CanopenPdo, PackingMatchesCanopensPdoMaps) {
  for (const auto& c : cia402_golden().at("pdo")) {
    co::PdoMapping m;
    for (const auto& e : c.at("entries")) {
      ASSERT_TRUE(m.add({e.at("index").get<std::uint16_t>(), e.at("subindex").get<std::uint8_t>(),
                         e.at("bits").get<std::uint8_t>()}));
    }
    ASSERT_TRUE(m.is_valid());
    std::vector<std::uint32_t> values;
    for (const auto& v : c.at("values")) values.push_back(static_cast<std::uint32_t>(v.get<std::int64_t>()));
    std::array<std::uint8_t, 8> out{};
    const std::size_t n = co::pack_pdo(m, values, out);
    EXPECT_EQ(n, m.bytes());
    EXPECT_EQ(tohex(std::span<const std::uint8_t>(out.data(), n)), c.at("data").get<std::string>());
    std::array<std::uint32_t, 8> back{};
    ASSERT_TRUE(co::unpack_pdo(m, unhex(c.at("data").get<std::string>()), back));
    for (std::size_t i = 0; i < m.count; ++i) {
      const std::uint32_t mask = m.entries[i].bits == 32 ? 0xFFFFFFFFU : (1U << m.entries[i].bits) - 1U;
      EXPECT_EQ(back[i], values[i] & mask);
    }
  }
}

TEST(CanopenPdo, SignExtension) {
  EXPECT_EQ(co::sign_extend(0xFA24, 16), -1500);
  EXPECT_EQ(co::sign_extend(0xFF, 8), -1);
  EXPECT_EQ(co::sign_extend(0x7F, 8), 127);
  EXPECT_EQ(co::sign_extend(0xFFFE1DC0, 32), -123456);
}

TEST(CanopenPdo, MappingEntriesAndLimits) {
  constexpr co::PdoMapEntry e{0x607A, 0, 32};
  static_assert(co::encode_map_entry(e) == 0x607A0020U);
  static_assert(co::decode_map_entry(0x60410010U) == co::PdoMapEntry{0x6041, 0, 16});
  co::PdoMapping m;
  for (int i = 0; i < 2; ++i) ASSERT_TRUE(m.add({0x607A, 0, 32}));
  EXPECT_TRUE(m.is_valid());
  EXPECT_TRUE(m.add({0x6040, 0, 16}));
  EXPECT_FALSE(m.is_valid());  // 10 bytes
  co::PdoMapping odd;
  odd.add({0x6040, 0, 12});
  EXPECT_FALSE(odd.is_valid());
  std::array<std::uint8_t, 8> out{};
  const std::array<std::uint32_t, 1> one{1};
  EXPECT_EQ(co::pack_pdo(odd, one, out), 0u);
  co::PdoMapping ok;
  ok.add({0x6041, 0, 16});
  std::array<std::uint32_t, 1> v{};
  EXPECT_FALSE(co::unpack_pdo(ok, std::array<std::uint8_t, 1>{1}, v));  // shorter than the mapping
  EXPECT_EQ(ok.find(0x6041), 0);
  EXPECT_EQ(ok.find(0x6040), -1);
}

TEST(CanopenCodecs, DecodeAndEncodeAllocateNothing) {
  const auto& c = sdo_case("upload_segmented_device_name");
  std::vector<Frame> frames;
  for (const auto& j : c.at("frames")) frames.push_back(golden_frame(j));
  co::PdoMapping m;
  m.add({0x6041, 0, 16});
  m.add({0x6064, 0, 32});
  servoloop::test::AllocationGuard g;
  std::size_t decoded = 0;
  for (const Frame& f : frames) {
    const auto msg = co::decode_sdo_response(f.payload());
    std::array<std::uint8_t, 8> b{};
    if (msg) co::encode_sdo(*msg, b);
    decoded += msg.has_value();
  }
  Frame f;
  co::encode_sync(f);
  co::encode_nmt(co::NmtCommand::kStart, 0, f);
  const auto hb = co::decode_heartbeat(Frame::classic(0x705, std::array<std::uint8_t, 1>{5}));
  std::array<std::uint8_t, 8> out{};
  const std::array<std::uint32_t, 2> vals{0x27, 0xFFFFFFFF};
  const auto n = co::pack_pdo(m, vals, out);
  EXPECT_EQ(g.count(), 0u);
  EXPECT_EQ(decoded, frames.size());
  EXPECT_TRUE(hb.has_value());
  EXPECT_EQ(n, 6u);
}
