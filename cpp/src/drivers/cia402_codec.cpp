#include "servoloop/drivers/cia402_codec.hpp"

#include <cmath>
#include <limits>
#include <numbers>

namespace servoloop::drivers::cia402 {

namespace {

struct StatePattern {
  std::uint16_t mask;
  std::uint16_t value;
  State state;
};

// The profile's statusword table (bits 0..3, 5, 6; x = don't care).
constexpr StatePattern kPatterns[] = {
    {0x4F, 0x00, State::kNotReadyToSwitchOn},  // x0xx 0000
    {0x4F, 0x40, State::kSwitchOnDisabled},    // x1xx 0000
    {0x6F, 0x21, State::kReadyToSwitchOn},     // x01x 0001
    {0x6F, 0x23, State::kSwitchedOn},          // x01x 0011
    {0x6F, 0x27, State::kOperationEnabled},    // x01x 0111
    {0x6F, 0x07, State::kQuickStopActive},     // x00x 0111
    {0x4F, 0x0F, State::kFaultReactionActive}, // x0xx 1111
    {0x4F, 0x08, State::kFault},               // x0xx 1000
};

template <class T>
T saturate(double x) noexcept {
  if (!std::isfinite(x)) return std::isnan(x) ? T{0} : (x > 0 ? std::numeric_limits<T>::max() : std::numeric_limits<T>::min());
  const double r = std::round(x);
  if (r >= static_cast<double>(std::numeric_limits<T>::max())) return std::numeric_limits<T>::max();
  if (r <= static_cast<double>(std::numeric_limits<T>::min())) return std::numeric_limits<T>::min();
  return static_cast<T>(r);
}

constexpr double kTwoPi = 2.0 * std::numbers::pi;

}  // namespace

std::optional<State> decode_state(std::uint16_t statusword) noexcept {
  for (const auto& p : kPatterns) {
    if ((statusword & p.mask) == p.value) return p.state;
  }
  return std::nullopt;
}

std::uint16_t encode_state(State state) noexcept {
  switch (state) {
    case State::kNotReadyToSwitchOn: return 0x0000;
    case State::kSwitchOnDisabled: return 0x0040;
    case State::kReadyToSwitchOn: return 0x0021 | sw::kVoltageEnabled;
    case State::kSwitchedOn: return 0x0023 | sw::kVoltageEnabled;
    case State::kOperationEnabled: return 0x0027 | sw::kVoltageEnabled;
    case State::kQuickStopActive: return 0x0007 | sw::kVoltageEnabled;
    case State::kFaultReactionActive: return 0x000F | sw::kVoltageEnabled;
    case State::kFault: return 0x0008;
  }
  return 0;
}

std::string_view state_name(State state) noexcept {
  switch (state) {
    case State::kNotReadyToSwitchOn: return "Not ready to switch on";
    case State::kSwitchOnDisabled: return "Switch on disabled";
    case State::kReadyToSwitchOn: return "Ready to switch on";
    case State::kSwitchedOn: return "Switched on";
    case State::kOperationEnabled: return "Operation enabled";
    case State::kQuickStopActive: return "Quick stop active";
    case State::kFaultReactionActive: return "Fault reaction active";
    case State::kFault: return "Fault";
  }
  return "unknown";
}

Command decode_command(std::uint16_t cw) noexcept {
  // Order matters: the profile's table lets bit 1 (enable voltage) = 0 override everything but
  // fault reset, and bit 2 (quick stop, active low) override shutdown / switch on.
  if ((cw & cw::kFaultReset) != 0) return Command::kFaultReset;
  if ((cw & 0x02) == 0) return Command::kDisableVoltage;
  if ((cw & 0x04) == 0) return Command::kQuickStop;
  if ((cw & 0x01) == 0) return Command::kShutdown;
  return (cw & 0x08) != 0 ? Command::kEnableOperation : Command::kSwitchOn;
}

std::uint16_t controlword_toward_enabled(State state, std::uint16_t previous, bool allow_fault_reset) noexcept {
  switch (state) {
    case State::kSwitchOnDisabled: return cw::kShutdown;
    case State::kReadyToSwitchOn: return cw::kSwitchOn;
    case State::kSwitchedOn:
    case State::kOperationEnabled: return cw::kEnableOperation;
    // Transition 12 (quick stop -> switch on disabled) is mandatory; 16 (back to enabled) is not.
    case State::kQuickStopActive: return cw::kDisableVoltage;
    case State::kFault:
      if (!allow_fault_reset) return cw::kDisableVoltage;
      return (previous & cw::kFaultReset) != 0 ? cw::kDisableVoltage : cw::kFaultReset;
    case State::kNotReadyToSwitchOn:
    case State::kFaultReactionActive: return cw::kDisableVoltage;
  }
  return cw::kDisableVoltage;
}

std::uint16_t controlword_toward_disabled(State state) noexcept {
  switch (state) {
    case State::kOperationEnabled: return cw::kSwitchOn;  // "disable operation"
    case State::kSwitchedOn: return cw::kShutdown;
    default: return cw::kDisableVoltage;
  }
}

std::optional<Mode> decode_mode(std::int8_t value) noexcept {
  switch (value) {
    case 8: return Mode::kCyclicSyncPosition;
    case 9: return Mode::kCyclicSyncVelocity;
    case 10: return Mode::kCyclicSyncTorque;
    default: return std::nullopt;
  }
}

std::string_view mode_name(Mode mode) noexcept {
  switch (mode) {
    case Mode::kCyclicSyncPosition: return "csp";
    case Mode::kCyclicSyncVelocity: return "csv";
    case Mode::kCyclicSyncTorque: return "cst";
  }
  return "unknown";
}

std::optional<Mode> mode_from_name(std::string_view name) noexcept {
  if (name.size() != 3) return std::nullopt;
  char lower[3];
  for (std::size_t i = 0; i < 3; ++i) {
    const char c = name[i];
    lower[i] = (c >= 'A' && c <= 'Z') ? static_cast<char>(c - 'A' + 'a') : c;
  }
  const std::string_view n(lower, 3);
  for (const Mode m : {Mode::kCyclicSyncPosition, Mode::kCyclicSyncVelocity, Mode::kCyclicSyncTorque}) {
    if (n == mode_name(m)) return m;
  }
  return std::nullopt;
}

bool Scaling::is_valid() const noexcept {
  const auto ok = [](double x) { return std::isfinite(x) && x > 0.0; };
  return ok(increments_per_rev) && ok(gear_ratio) && ok(rated_torque_nm);
}

namespace {
// Drive velocity units per motor revolution per second.
double velocity_units_per_rev_s(const Scaling& s) noexcept {
  switch (s.velocity_unit) {
    case VelocityUnit::kIncrementsPerSecond: return s.increments_per_rev;
    case VelocityUnit::kRpm: return 60.0;
    case VelocityUnit::kDeciRpm: return 600.0;
  }
  return s.increments_per_rev;
}
}  // namespace

std::int32_t Scaling::position_to_drive(double position_rad) const noexcept {
  return saturate<std::int32_t>(position_rad / kTwoPi * gear_ratio * increments_per_rev);
}

double Scaling::position_from_drive(std::int32_t increments) const noexcept {
  return static_cast<double>(increments) / increments_per_rev / gear_ratio * kTwoPi;
}

std::int32_t Scaling::velocity_to_drive(double velocity_rad_s) const noexcept {
  return saturate<std::int32_t>(velocity_rad_s / kTwoPi * gear_ratio * velocity_units_per_rev_s(*this));
}

double Scaling::velocity_from_drive(std::int32_t value) const noexcept {
  return static_cast<double>(value) / velocity_units_per_rev_s(*this) / gear_ratio * kTwoPi;
}

std::int16_t Scaling::torque_to_drive(double torque_nm) const noexcept {
  return saturate<std::int16_t>(torque_nm / gear_ratio / rated_torque_nm * 1000.0);
}

double Scaling::torque_from_drive(std::int16_t per_mille) const noexcept {
  return static_cast<double>(per_mille) / 1000.0 * rated_torque_nm * gear_ratio;
}

}  // namespace servoloop::drivers::cia402
