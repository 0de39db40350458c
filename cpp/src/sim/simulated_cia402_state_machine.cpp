// SimulatedCia402Drive's CiA 402 state machine (controlword, faults, statusword) and its CSP /
// CSV / CST control: a position P -> velocity PI cascade (Beckhoff AX5000 structure).
#include "servoloop/sim/simulated_cia402_drive.hpp"

#include <algorithm>
#include <cmath>

#include "simulated_cia402_objects.hpp"

namespace servoloop::sim {

namespace c402 = drivers::cia402;
namespace od = drivers::cia402::od;
using c402::State;
using namespace cia402_detail;

// ---- state machine and control laws --------------------------------------------------------------

void SimulatedCia402Drive::enter(State s) noexcept {
  if (s == State::kQuickStopActive && state_ != State::kQuickStopActive) {
    quick_stop_velocity_rad_s_ = velocity_rad_s();  // the ramp starts at the joint's velocity
  }
  if (s == State::kOperationEnabled && state_ != State::kOperationEnabled) {
    // Start from where the joint is, so a stale target never makes it jump.
    set(od::kTargetPosition, 0, get(od::kPositionActual));
    since_rpdo_s_ = 0.0;
    following_error_s_ = 0.0;
    velocity_integral_nm_ = 0.0;
    timed_out_ = false;
  }
  state_ = s;
  set(od::kStatusword, 0, statusword());
}

void SimulatedCia402Drive::on_controlword(std::uint16_t cw) noexcept {
  const bool reset_edge = (cw & c402::cw::kFaultReset) != 0 && (last_controlword_ & c402::cw::kFaultReset) == 0;
  last_controlword_ = cw;
  apply_command(c402::decode_command(cw), reset_edge);
}

void SimulatedCia402Drive::apply_command(c402::Command c, bool reset_edge) noexcept {
  using C = c402::Command;
  switch (state_) {
    case State::kFault:
      if (reset_edge) {
        set(od::kErrorCode, 0, 0);
        set(kErrorRegister, 0, 0);
        set(kCia402InjectFaultIndex, 0, 0);
        send_emcy(0x0000);  // error reset
        enter(State::kSwitchOnDisabled);
      }
      break;
    case State::kSwitchOnDisabled:
      if (c == C::kShutdown) enter(State::kReadyToSwitchOn);
      break;
    case State::kReadyToSwitchOn:
      if (c == C::kSwitchOn) enter(State::kSwitchedOn);
      if (c == C::kEnableOperation) enter(State::kOperationEnabled);  // transitions 3 + 4 at once
      if (c == C::kDisableVoltage || c == C::kQuickStop) enter(State::kSwitchOnDisabled);
      break;
    case State::kSwitchedOn:
      if (c == C::kEnableOperation) enter(State::kOperationEnabled);
      if (c == C::kShutdown) enter(State::kReadyToSwitchOn);
      if (c == C::kDisableVoltage || c == C::kQuickStop) enter(State::kSwitchOnDisabled);
      break;
    case State::kOperationEnabled:
      if (c == C::kSwitchOn) enter(State::kSwitchedOn);
      if (c == C::kShutdown) enter(State::kReadyToSwitchOn);
      if (c == C::kDisableVoltage) enter(State::kSwitchOnDisabled);
      if (c == C::kQuickStop) enter(State::kQuickStopActive);
      break;
    case State::kQuickStopActive:
      if (c == C::kDisableVoltage) enter(State::kSwitchOnDisabled);
      // Transition 16 exists only with a quick stop option that stays in Quick stop active (5..8).
      if (c == C::kEnableOperation && get(od::kQuickStopOption) >= 5 && get(od::kQuickStopOption) <= 8) {
        enter(State::kOperationEnabled);
      }
      break;
    case State::kNotReadyToSwitchOn:
    case State::kFaultReactionActive: break;  // these leave by themselves
  }
}

void SimulatedCia402Drive::raise_fault(std::uint16_t code, std::uint8_t register_bits) noexcept {
  if (state_ == State::kFault || state_ == State::kFaultReactionActive) return;
  ++counters_.faults;
  set(od::kErrorCode, 0, code);
  set(kErrorRegister, 0, kRegisterGeneric | register_bits);
  enter(State::kFaultReactionActive);
  send_emcy(code);
}

double SimulatedCia402Drive::quick_stop_deceleration_rad_s2() const noexcept {
  // 6085h is in increments/s^2 (motor side), the velocity unit per second.
  return static_cast<double>(get(od::kQuickStopDeceleration)) * scaling_.velocity_from_drive(1);
}

void SimulatedCia402Drive::quick_stop_step(double dt_s) noexcept {
  // 605Ah: 0 disables at once; 1..4 ramp, then Switch on disabled; 5..8 ramp, then stay in Quick
  // stop active. Slow-down ramp (6084h), current and voltage limit are all the 6085h ramp here.
  const auto option = static_cast<std::int16_t>(get(od::kQuickStopOption));
  if (option == 0) {
    enter(State::kSwitchOnDisabled);
    return;
  }
  const double step = quick_stop_deceleration_rad_s2() * dt_s;
  const double v = quick_stop_velocity_rad_s_;
  quick_stop_velocity_rad_s_ = std::abs(v) <= step ? 0.0 : v - std::copysign(step, v);
  if (quick_stop_velocity_rad_s_ == 0.0 && !(option >= 5 && option <= 8)) enter(State::kSwitchOnDisabled);
}

std::uint16_t SimulatedCia402Drive::statusword() const noexcept {
  std::uint16_t s = static_cast<std::uint16_t>(c402::encode_state(state_) | c402::sw::kRemote);
  if (state_ == State::kOperationEnabled && following_error_s_ > 0.0) s |= c402::sw::kFollowingError;
  return s;
}

double SimulatedCia402Drive::velocity_loop(double command_rad_s, double torque_ff_nm, double limit_nm,
                                           double dt_s) noexcept {
  const double error = command_rad_s - velocity_rad_s();
  const double kv = params_.kv_nm_s_per_rad;
  const double wanted = kv * error + velocity_integral_nm_ + torque_ff_nm;
  const double tau = std::clamp(wanted, -limit_nm, limit_nm);
  // Anti-windup by conditional integration: at the torque limit the integral only moves back
  // out of saturation, and it never exceeds the limit itself.
  const double tn = params_.velocity_integral_time_s;
  if (tn > 0.0 && (tau == wanted || error * wanted < 0.0)) {
    velocity_integral_nm_ = std::clamp(velocity_integral_nm_ + kv / tn * error * dt_s, -limit_nm, limit_nm);
  }
  return tau;
}

double SimulatedCia402Drive::control_torque(double dt_s) noexcept {
  const auto& s = scaling_;
  const double limit = s.torque_from_drive(static_cast<std::int16_t>(get(od::kMaxTorque)));
  if (state_ == State::kQuickStopActive) {
    // The velocity loop follows the ramp, its deceleration through the joint inertia fed forward.
    const double ramp = quick_stop_velocity_rad_s_;
    const double a = ramp == 0.0 ? 0.0 : std::copysign(quick_stop_deceleration_rad_s2(), ramp);
    return velocity_loop(ramp, -plant_.params().joint_inertia() * a, limit, dt_s);
  }
  if (state_ != State::kOperationEnabled) {
    velocity_integral_nm_ = 0.0;
    return 0.0;
  }
  const double t_ff = s.torque_from_drive(static_cast<std::int16_t>(get_signed(od::kTorqueOffset)));
  const double v_ff = s.velocity_from_drive(get_signed(od::kVelocityOffset));
  switch (c402::decode_mode(static_cast<std::int8_t>(get(od::kModesDisplay))).value_or(c402::Mode::kCyclicSyncTorque)) {
    case c402::Mode::kCyclicSyncPosition: {
      const std::int32_t target = get_signed(od::kTargetPosition);
      const std::uint32_t window = get(od::kFollowingErrorWindow);
      const double error = std::abs(static_cast<double>(target) - static_cast<double>(get_signed(od::kPositionActual)));
      following_error_s_ = (window != kFollowingErrorOff && error > window) ? following_error_s_ + dt_s : 0.0;
      if (following_error_s_ * 1000.0 > static_cast<double>(get(od::kFollowingErrorTimeout))) {
        raise_fault(kEmcyFollowingError, kRegisterProfile);
        return 0.0;
      }
      const double v_cmd = params_.position_gain_per_s * (s.position_from_drive(target) - position_rad()) + v_ff;
      return velocity_loop(v_cmd, t_ff, limit, dt_s);
    }
    case c402::Mode::kCyclicSyncVelocity:
      return velocity_loop(s.velocity_from_drive(get_signed(od::kTargetVelocity)) + v_ff, t_ff, limit, dt_s);
    case c402::Mode::kCyclicSyncTorque: break;
  }
  velocity_integral_nm_ = 0.0;  // CST: the velocity loop is not in use
  return std::clamp(s.torque_from_drive(static_cast<std::int16_t>(get_signed(od::kTargetTorque))) + t_ff, -limit, limit);
}

void SimulatedCia402Drive::update_actuals() noexcept {
  const auto& s = scaling_;
  set(od::kPositionActual, 0, static_cast<std::uint32_t>(s.position_to_drive(position_rad())));
  set(od::kVelocityActual, 0, static_cast<std::uint32_t>(s.velocity_to_drive(velocity_rad_s())));
  set(od::kTorqueActual, 0, static_cast<std::uint16_t>(s.torque_to_drive(torque_nm())));
  set(od::kStatusword, 0, statusword());
}

}  // namespace servoloop::sim
