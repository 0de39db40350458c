// DcMotor against closed-form solutions: first-order velocity step response (no Coulomb),
// breakaway and stopping under Coulomb friction, torque saturation.
#include <gtest/gtest.h>

#include <cmath>

#include "alloc_counter.hpp"
#include "servoloop/core/error.hpp"
#include "servoloop/sim/dc_motor.hpp"

using servoloop::ConfigError;
using servoloop::sim::DcMotor;
using servoloop::sim::DcMotorParams;

namespace {

constexpr double kDt = 1e-4;  // the simulator's default sub-step [s]

DcMotorParams geared(double viscous, double coulomb, double limit = INFINITY) {
  DcMotorParams p;
  p.rotor_inertia = 1e-3;
  p.gear_ratio = 3.0;
  p.load_inertia = 0.01;  // J = 1e-3 * 9 + 0.01 = 0.019
  p.viscous = viscous;
  p.coulomb = coulomb;
  p.torque_limit = limit;
  return p;
}

/// v(t) for J dv/dt = u - b v from rest.
double first_order_velocity(double u, double b, double j, double t) { return u / b * (1.0 - std::exp(-b * t / j)); }
/// Its integral, p(t) - p(0).
double first_order_position(double u, double b, double j, double t) {
  return u / b * (t - j / b * (1.0 - std::exp(-b * t / j)));
}

}  // namespace

TEST(DcMotor, JointInertiaReflectsTheRotorThroughTheGear) {
  EXPECT_DOUBLE_EQ(geared(0, 0).joint_inertia(), 0.019);
}

TEST(DcMotor, StepResponseWithoutCoulombMatchesTheFirstOrderSolution) {
  const auto p = geared(0.05, 0.0);
  const double j = p.joint_inertia();
  const double u = 0.5;
  DcMotor m{p, 0.3};
  const double v_ss = u / p.viscous;  // 10 rad/s, reached with time constant J/b = 0.38 s
  for (int k = 1; k <= 20000; ++k) {
    m.step(u, kDt);
    if (k % 1000 == 0) {
      const double t = k * kDt;
      EXPECT_NEAR(m.state().velocity_rad_s, first_order_velocity(u, p.viscous, j, t), 1e-3 * v_ss) << t;
      EXPECT_NEAR(m.state().position_rad - 0.3, first_order_position(u, p.viscous, j, t),
                  1e-3 * first_order_position(u, p.viscous, j, t) + 1e-4)
          << t;
    }
  }
  EXPECT_NEAR(m.state().velocity_rad_s, v_ss * (1 - std::exp(-2.0 * p.viscous / j)), 1e-3 * v_ss);
  EXPECT_DOUBLE_EQ(m.state().torque_nm, u);
  EXPECT_FALSE(m.state().stuck);
}

TEST(DcMotor, StictionHoldsBelowTheCoulombTorqueAndBreaksAwayAbove) {
  const auto p = geared(0.05, 0.2);
  DcMotor m{p, 1.0};
  for (int k = 0; k < 10000; ++k) m.step(0.15, kDt);
  EXPECT_EQ(m.state().velocity_rad_s, 0.0);
  EXPECT_EQ(m.state().position_rad, 1.0);
  EXPECT_TRUE(m.state().stuck);
  EXPECT_DOUBLE_EQ(m.state().friction_nm, -0.15);
  for (int k = 0; k < 10000; ++k) m.step(-0.2, kDt);  // exactly at the breakaway torque: held
  EXPECT_EQ(m.state().position_rad, 1.0);

  // Above it the motion is first order again with the net torque u - c.
  const double j = p.joint_inertia();
  for (int k = 1; k <= 5000; ++k) m.step(0.3, kDt);
  EXPECT_NEAR(m.state().velocity_rad_s, first_order_velocity(0.3 - 0.2, p.viscous, j, 0.5), 2e-3);
  EXPECT_FALSE(m.state().stuck);
  EXPECT_DOUBLE_EQ(m.state().friction_nm, -0.2);
}

TEST(DcMotor, CoulombFrictionStopsTheMotionAtTheAnalyticTimeWithoutChattering) {
  const auto p = geared(0.05, 0.2);
  const double j = p.joint_inertia();
  DcMotor m{p, 0.0, 4.0};
  // J dv/dt = -b v - c from v0: v(t) = (v0 + c/b) e^{-bt/J} - c/b, zero at t* = J/b ln(1 + b v0 / c).
  const double t_stop = j / p.viscous * std::log(1.0 + p.viscous * 4.0 / p.coulomb);
  int stop_step = -1;
  int sign_changes = 0;
  double last_v = 4.0;
  for (int k = 1; k <= 20000; ++k) {
    m.step(0.0, kDt);
    const double v = m.state().velocity_rad_s;
    if (v * last_v < 0) ++sign_changes;
    if (v != 0.0) last_v = v;
    if (stop_step < 0 && v == 0.0) stop_step = k;
  }
  ASSERT_GT(stop_step, 0);
  EXPECT_NEAR(stop_step * kDt, t_stop, 5 * kDt);
  EXPECT_EQ(sign_changes, 0);
  EXPECT_EQ(m.state().velocity_rad_s, 0.0);
  EXPECT_TRUE(m.state().stuck);
  const double p_stop = m.state().position_rad;
  for (int k = 0; k < 1000; ++k) m.step(0.1, kDt);  // below breakaway: stays put
  EXPECT_EQ(m.state().position_rad, p_stop);
}

TEST(DcMotor, TorqueIsSaturatedAtTheLimitAndNanCountsAsZero) {
  const auto p = geared(0.05, 0.0, 2.0);
  DcMotor m{p};
  for (int k = 1; k <= 5000; ++k) m.step(100.0, kDt);
  EXPECT_DOUBLE_EQ(m.state().torque_nm, 2.0);
  EXPECT_NEAR(m.state().velocity_rad_s, first_order_velocity(2.0, p.viscous, p.joint_inertia(), 0.5), 2e-3);
  m.step(-1e9, kDt);
  EXPECT_DOUBLE_EQ(m.state().torque_nm, -2.0);
  m.step(std::nan(""), kDt);
  EXPECT_DOUBLE_EQ(m.state().torque_nm, 0.0);
  const double v = m.state().velocity_rad_s;
  m.step(1.0, 0.0);  // no time, no change
  EXPECT_EQ(m.state().velocity_rad_s, v);
}

TEST(DcMotor, RejectsUnphysicalParameters) {
  auto p = geared(0, 0);
  p.rotor_inertia = 0.0;
  p.load_inertia = 0.0;
  EXPECT_THROW(DcMotor{p}, ConfigError);
  p = geared(0, 0);
  p.viscous = -1.0;
  EXPECT_THROW(DcMotor{p}, ConfigError);
  p = geared(0, 0);
  p.coulomb = std::nan("");
  EXPECT_THROW(DcMotor{p}, ConfigError);
  p = geared(0, 0);
  p.torque_limit = 0.0;
  EXPECT_THROW(DcMotor{p}, ConfigError);
  p = geared(0, 0);
  p.gear_ratio = 0.0;
  EXPECT_THROW(DcMotor{p}, ConfigError);
}

TEST(DcMotor, StepDoesNotAllocate) {
  DcMotor m{geared(0.05, 0.2, 5.0)};
  servoloop::test::AllocationGuard guard;
  for (int k = 0; k < 10000; ++k) m.step(std::sin(k * 1e-3), kDt);
  EXPECT_EQ(guard.count(), 0u);
}
