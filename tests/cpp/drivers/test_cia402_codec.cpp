// CiA 402 codec against the Python canopen library's tables (canopen.profiles.p402, captured in
// tests/data/cia402_golden.json): the statusword decode for all 65536 words, the controlword of
// every step toward Operation Enabled and back, the mode numbers; scaling checked on values
// worked out by hand from the definitions.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <map>
#include <numbers>
#include <string>

#include "alloc_counter.hpp"
#include "servoloop/drivers/cia402_codec.hpp"
#include "test_cia402_golden.hpp"

namespace c402 = servoloop::drivers::cia402;
using c402::State;
using servoloop::test::cia402_golden;

namespace {

const std::map<std::string, State>& canopen_names() {
  static const std::map<std::string, State> names{
      {"NOT READY TO SWITCH ON", State::kNotReadyToSwitchOn}, {"SWITCH ON DISABLED", State::kSwitchOnDisabled},
      {"READY TO SWITCH ON", State::kReadyToSwitchOn},        {"SWITCHED ON", State::kSwitchedOn},
      {"OPERATION ENABLED", State::kOperationEnabled},        {"QUICK STOP ACTIVE", State::kQuickStopActive},
      {"FAULT REACTION ACTIVE", State::kFaultReactionActive}, {"FAULT", State::kFault}};
  return names;
}

/// canopen's BaseNode402.state: the first SW_MASK entry that matches, else "UNKNOWN".
std::string canopen_state(std::uint16_t sw) {
  for (const auto& [name, mv] : cia402_golden().at("cia402").at("sw_mask").items()) {
    if ((sw & mv[0].get<int>()) == mv[1].get<int>()) return name;
  }
  return "UNKNOWN";
}

int canopen_controlword(const std::string& from, const std::string& to) {
  for (const auto& t : cia402_golden().at("cia402").at("transitions")) {
    if (t.at("from") == from && t.at("to") == to) return t.at("controlword").get<int>();
  }
  ADD_FAILURE() << "canopen has no transition " << from << " -> " << to;
  return -1;
}

}  // namespace

TEST(Cia402State, DecodeAgreesWithCanopenForEveryStatusword) {
  std::size_t undefined = 0;
  for (std::uint32_t sw = 0; sw <= 0xFFFF; ++sw) {
    const auto ours = c402::decode_state(static_cast<std::uint16_t>(sw));
    const std::string theirs = canopen_state(static_cast<std::uint16_t>(sw));
    if (theirs == "UNKNOWN") {
      EXPECT_FALSE(ours.has_value()) << std::hex << sw;
      ++undefined;
    } else {
      ASSERT_TRUE(ours.has_value()) << std::hex << sw;
      EXPECT_EQ(*ours, canopen_names().at(theirs)) << std::hex << sw;
    }
  }
  EXPECT_GT(undefined, 0u);  // the profile leaves some patterns undefined
}

TEST(Cia402State, EncodedStatuswordsDecodeToTheirState) {
  for (const auto& [name, s] : canopen_names()) {
    EXPECT_EQ(c402::decode_state(c402::encode_state(s)), s) << name;
    EXPECT_EQ(canopen_state(c402::encode_state(s)), name);
  }
  EXPECT_EQ(c402::state_name(State::kOperationEnabled), "Operation enabled");
}

TEST(Cia402Controlword, EachStepTowardEnabledIsCanopensTransition) {
  for (const auto& [from, to] : cia402_golden().at("cia402").at("next_state_toward_enabled").items()) {
    const State s = canopen_names().at(from);
    if (s == State::kFaultReactionActive) {
      // Leaves by itself (canopen has no controlword for it); we send "disable voltage" meanwhile.
      EXPECT_EQ(c402::controlword_toward_enabled(s, 0), c402::cw::kDisableVoltage);
      continue;
    }
    EXPECT_EQ(c402::controlword_toward_enabled(s, 0), canopen_controlword(from, to.get<std::string>())) << from;
  }
  EXPECT_EQ(c402::controlword_toward_enabled(State::kOperationEnabled, 0x0F), c402::cw::kEnableOperation);
}

TEST(Cia402Controlword, FaultResetNeedsARisingEdgeAndCanBeWithheld) {
  std::uint16_t cw = 0;
  int edges = 0;
  for (int i = 0; i < 6; ++i) {
    const std::uint16_t next = c402::controlword_toward_enabled(State::kFault, cw);
    if ((next & 0x80) && !(cw & 0x80)) ++edges;
    cw = next;
  }
  EXPECT_EQ(edges, 3);  // every other call
  EXPECT_EQ(c402::controlword_toward_enabled(State::kFault, 0, false) & 0x80, 0);
}

TEST(Cia402Controlword, StepsTowardDisabledAreCanopensTransitions) {
  EXPECT_EQ(c402::controlword_toward_disabled(State::kOperationEnabled),
            canopen_controlword("OPERATION ENABLED", "SWITCHED ON"));
  EXPECT_EQ(c402::controlword_toward_disabled(State::kSwitchedOn), canopen_controlword("SWITCHED ON", "READY TO SWITCH ON"));
  EXPECT_EQ(c402::controlword_toward_disabled(State::kReadyToSwitchOn),
            canopen_controlword("READY TO SWITCH ON", "SWITCH ON DISABLED"));
  EXPECT_EQ(c402::controlword_toward_disabled(State::kQuickStopActive),
            canopen_controlword("QUICK STOP ACTIVE", "SWITCH ON DISABLED"));
}

TEST(Cia402Controlword, CommandsOfEveryCanopenTransitionDecodeToTheirMeaning) {
  for (const auto& t : cia402_golden().at("cia402").at("transitions")) {
    const auto cw = t.at("controlword").get<std::uint16_t>();
    const std::string to = t.at("to");
    const std::string from = t.at("from");
    if (from == "NOT READY TO SWITCH ON") continue;  // automatic transition, cw ignored
    const c402::Command c = c402::decode_command(cw);
    if (to == "SWITCH ON DISABLED") {
      EXPECT_TRUE(c == c402::Command::kDisableVoltage || c == c402::Command::kFaultReset) << from;
    } else if (to == "READY TO SWITCH ON") {
      EXPECT_EQ(c, c402::Command::kShutdown);
    } else if (to == "SWITCHED ON") {
      EXPECT_EQ(c, c402::Command::kSwitchOn);
    } else if (to == "OPERATION ENABLED") {
      EXPECT_EQ(c, c402::Command::kEnableOperation);
    } else if (to == "QUICK STOP ACTIVE") {
      EXPECT_EQ(c, c402::Command::kQuickStop);
    }
  }
}

TEST(Cia402Mode, NumbersAreCanopens) {
  for (const auto& [name, value] : cia402_golden().at("cia402").at("operation_modes").items()) {
    const auto m = c402::mode_from_name(name);
    ASSERT_TRUE(m.has_value()) << name;
    EXPECT_EQ(static_cast<int>(*m), value.get<int>());
    EXPECT_EQ(c402::decode_mode(static_cast<std::int8_t>(value.get<int>())), m);
    EXPECT_EQ(c402::mode_name(*m), name);
  }
  EXPECT_FALSE(c402::decode_mode(1).has_value());  // profile position: not a cyclic mode
  EXPECT_FALSE(c402::mode_from_name("pp").has_value());
  EXPECT_EQ(c402::mode_from_name("CSV"), c402::Mode::kCyclicSyncVelocity);
}

TEST(Cia402Scaling, PositionVelocityTorqueBothWays) {
  c402::Scaling s;
  s.increments_per_rev = 4096;
  s.gear_ratio = 10;        // 10 motor turns per joint turn
  s.rated_torque_nm = 0.5;  // motor side
  const double pi = std::numbers::pi;
  // Half a joint turn = 5 motor turns = 20480 increments.
  EXPECT_EQ(s.position_to_drive(pi), 20480);
  EXPECT_NEAR(s.position_from_drive(20480), pi, 1e-12);
  EXPECT_EQ(s.position_to_drive(-pi / 2), -10240);
  // 1 joint turn/s = 10 motor turns/s = 40960 increments/s = 600 rpm = 6000 x 0.1 rpm.
  EXPECT_EQ(s.velocity_to_drive(2 * pi), 40960);
  s.velocity_unit = c402::VelocityUnit::kRpm;
  EXPECT_EQ(s.velocity_to_drive(2 * pi), 600);
  EXPECT_NEAR(s.velocity_from_drive(600), 2 * pi, 1e-12);
  s.velocity_unit = c402::VelocityUnit::kDeciRpm;
  EXPECT_EQ(s.velocity_to_drive(2 * pi), 6000);
  // 5 N m at the joint = 0.5 N m at the motor = 1000 per mille of the rated torque.
  EXPECT_EQ(s.torque_to_drive(5.0), 1000);
  EXPECT_NEAR(s.torque_from_drive(-250), -1.25, 1e-12);
  EXPECT_TRUE(s.is_valid());
}

TEST(Cia402Scaling, SaturatesAndMapsNanToZero) {
  c402::Scaling s;
  EXPECT_EQ(s.position_to_drive(1e12), std::numeric_limits<std::int32_t>::max());
  EXPECT_EQ(s.position_to_drive(-1e12), std::numeric_limits<std::int32_t>::min());
  EXPECT_EQ(s.torque_to_drive(1e9), std::numeric_limits<std::int16_t>::max());
  EXPECT_EQ(s.position_to_drive(std::nan("")), 0);
  EXPECT_EQ(s.velocity_to_drive(std::numeric_limits<double>::infinity()), std::numeric_limits<std::int32_t>::max());
  s.gear_ratio = 0;
  EXPECT_FALSE(s.is_valid());
  s.gear_ratio = std::nan("");
  EXPECT_FALSE(s.is_valid());
}

TEST(Cia402Codec, AllocatesNothing) {
  c402::Scaling s;
  servoloop::test::AllocationGuard g;
  std::uint32_t acc = 0;
  for (std::uint32_t sw = 0; sw < 0x100; ++sw) {
    const auto st = c402::decode_state(static_cast<std::uint16_t>(sw));
    if (st) acc += c402::controlword_toward_enabled(*st, 0) + c402::controlword_toward_disabled(*st);
  }
  acc += static_cast<std::uint32_t>(s.position_to_drive(1.0) + s.velocity_to_drive(1.0) + s.torque_to_drive(0.1));
  EXPECT_EQ(g.count(), 0u);
  EXPECT_GT(acc, 0u);
}
