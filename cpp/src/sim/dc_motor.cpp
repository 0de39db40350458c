#include "servoloop/sim/dc_motor.hpp"

#include <algorithm>
#include <cmath>
#include <string>

#include "servoloop/core/error.hpp"

namespace servoloop::sim {

namespace {

void require(bool ok, const char* field, double value, const char* accepted) {
  if (!ok) {
    throw ConfigError(std::string("motor parameter ") + field + " = " + std::to_string(value) +
                      " is invalid (accepted: " + accepted + ")");
  }
}

double sign(double x) noexcept { return x > 0.0 ? 1.0 : (x < 0.0 ? -1.0 : 0.0); }

}  // namespace

void validate(const DcMotorParams& p) {
  require(std::isfinite(p.rotor_inertia) && p.rotor_inertia >= 0.0, "rotor_inertia", p.rotor_inertia,
          "finite, >= 0 kg m^2");
  require(std::isfinite(p.gear_ratio) && p.gear_ratio > 0.0, "gear_ratio", p.gear_ratio, "finite, > 0");
  require(std::isfinite(p.load_inertia) && p.load_inertia >= 0.0, "load_inertia", p.load_inertia,
          "finite, >= 0 kg m^2");
  require(p.joint_inertia() > 0.0, "inertia", p.joint_inertia(),
          "rotor_inertia * gear_ratio^2 + load_inertia > 0 kg m^2");
  require(std::isfinite(p.viscous) && p.viscous >= 0.0, "viscous", p.viscous, "finite, >= 0 N m s/rad");
  require(std::isfinite(p.coulomb) && p.coulomb >= 0.0, "coulomb", p.coulomb, "finite, >= 0 N m");
  require(p.torque_limit > 0.0, "torque_limit", p.torque_limit, "> 0 N m, or infinity");
}

DcMotor::DcMotor(const DcMotorParams& params, double position_rad, double velocity_rad_s)
    : params_(params), inertia_(params.joint_inertia()) {
  validate(params_);
  reset(position_rad, velocity_rad_s);
}

void DcMotor::reset(double position_rad, double velocity_rad_s) noexcept {
  state_ = DcMotorState{};
  state_.position_rad = position_rad;
  state_.velocity_rad_s = velocity_rad_s;
  state_.stuck = velocity_rad_s == 0.0;
}

void DcMotor::step(double torque_cmd_nm, double dt_s) noexcept {
  if (!(dt_s > 0.0)) return;
  const double limit = params_.torque_limit;
  const double tau = std::isnan(torque_cmd_nm) ? 0.0 : std::clamp(torque_cmd_nm, -limit, limit);
  const double c = params_.coulomb;
  const double v = state_.velocity_rad_s;
  state_.torque_nm = tau;

  // Velocities within what friction alone removes in one step count as "at rest": without this
  // band a slowly decaying motion would flip sign every step instead of coming to a stop.
  const double rest_band = c * dt_s / inertia_;
  if (std::abs(v) <= rest_band && std::abs(tau) <= c) {
    state_.velocity_rad_s = 0.0;
    state_.friction_nm = -tau;  // stiction balances whatever is applied
    state_.stuck = true;
    return;
  }
  // Kinetic friction opposes the motion, or the breakaway direction when starting from rest.
  const double friction = -c * (v != 0.0 ? sign(v) : sign(tau));
  // Viscous term implicit: stable for any b dt / J, exact steady state tau / b.
  double v_next = (inertia_ * v + dt_s * (tau + friction)) / (inertia_ + params_.viscous * dt_s);
  // Friction can stop a motion but never reverse it within a step: stop at zero and let the
  // next step decide between sticking and breaking away.
  if (v != 0.0 && sign(v_next) != sign(v)) v_next = 0.0;
  state_.velocity_rad_s = v_next;
  state_.friction_nm = friction;
  state_.stuck = false;
  state_.position_rad += v_next * dt_s;
}

}  // namespace servoloop::sim
