// Pid behaviour that follows from its definition (docs/pid.md): derivative sign and filter,
// no kick, moving average, measured velocity, setpoint weights, limits, anti-windup details,
// bumpless transfer, faults, wrap, dead zone and parameter validation.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <numbers>
#include <string>

#include "servoloop/control/pid.hpp"
#include "servoloop/core/error.hpp"

namespace {

using servoloop::ConfigError;
using servoloop::control::AntiWindup;
using servoloop::control::DerivativeMode;
using servoloop::control::Pid;
using servoloop::control::PidCompat;
using servoloop::control::PidParams;

constexpr double kH = 0.01;
constexpr double kNan = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();

PidParams pd(double kp, double kd, double tf = 0.0) {
  PidParams p = PidParams::parallel(1, kH, kp, 0.0, kd);
  p.tf_s.setConstant(tf);
  return p;
}

TEST(Pid, RisingMeasurementGivesNegativeD) {
  Pid pid(pd(0.0, 2.0));
  pid.update(0.0, 0.0);
  const double u = pid.update(0.0, 0.1);  // y rose by 0.1 in one period
  EXPECT_LT(pid.derivative()[0], 0.0);
  EXPECT_DOUBLE_EQ(u, -2.0 * 0.1 / kH);
}

TEST(Pid, FilteredDerivativeOfARampMatchesTheFirstOrderClosedForm) {
  // y = s t: D_k = -kd s (1 - ad^k) with ad = Tf/(Tf + h); the first sample has no difference.
  const double kd = 0.8, tf = 0.05, s = 3.0, ad = tf / (tf + kH);
  Pid pid(pd(0.0, kd, tf));
  for (int k = 0; k < 200; ++k) {
    pid.update(0.0, s * kH * k);
    EXPECT_NEAR(pid.derivative()[0], -kd * s * (1.0 - std::pow(ad, k)), 1e-12) << "k=" << k;
  }
}

TEST(Pid, NoDerivativeKickOnFirstSampleOrAfterReset) {
  PidParams p = pd(0.0, 5.0, 0.01);
  p.c.setConstant(1.0);  // derivative on error: a setpoint step would kick
  Pid pid(p);
  EXPECT_EQ(pid.update(3.0, -2.0), 0.0);
  EXPECT_NE(pid.update(4.0, -2.0), 0.0);  // a real change kicks with c = 1
  pid.reset();
  EXPECT_EQ(pid.update(10.0, 7.0), 0.0);
}

TEST(Pid, DerivativeOnMeasurementIgnoresSetpointSteps) {
  Pid on_measurement(pd(0.0, 5.0));
  PidParams p = pd(0.0, 5.0);
  p.c.setConstant(1.0);
  Pid on_error(p);
  on_measurement.update(0.0, 0.0);
  on_error.update(0.0, 0.0);
  EXPECT_EQ(on_measurement.update(1.0, 0.0), 0.0);
  EXPECT_DOUBLE_EQ(on_error.update(1.0, 0.0), 5.0 * 1.0 / kH);
}

TEST(Pid, MovingAverageOfTheLastThreeDerivatives) {
  // The course's lab PID: the D term uses the mean of the last three samples of de/dt.
  PidParams p = pd(0.0, 1.0);
  p.derivative = {DerivativeMode::kMovingAverage};
  p.derivative_window = 3;
  p.c.setConstant(1.0);
  Pid pid(p);
  const double y[] = {0.0, 1.0, 3.0, 6.0, 10.0, 15.0};  // dy/dt = 1, 2, 3, 4, 5 per h
  const double expect[] = {0.0, -1.0, -1.5, -2.0, -3.0, -4.0};
  for (int k = 0; k < 6; ++k) {
    EXPECT_NEAR(pid.update(0.0, y[k] * kH), expect[k], 1e-12) << "k=" << k;
  }
}

TEST(Pid, MeasuredVelocityIsUsedWithoutDifferentiatingY) {
  PidParams p = pd(0.0, 2.0);
  p.derivative = {DerivativeMode::kMeasured};
  Pid pid(p);
  EXPECT_DOUBLE_EQ(pid.update(0.0, 0.0, 0.0, 0.5), -1.0);
  EXPECT_DOUBLE_EQ(pid.update(0.0, 100.0, 0.0, 0.5), -1.0);  // a jump in y is not a velocity
  EXPECT_FALSE(pid.fault());
  pid.update(0.0, 0.0);  // velocity missing for a measured axis
  EXPECT_TRUE(pid.fault());
}

TEST(Pid, SetpointWeightB) {
  PidParams p = PidParams::parallel(1, kH, 2.0);
  p.b.setConstant(0.25);
  Pid pid(p);
  EXPECT_DOUBLE_EQ(pid.update(4.0, 1.0), 2.0 * (0.25 * 4.0 - 1.0));
}

TEST(Pid, FeedforwardIsAddedBeforeSaturation) {
  PidParams p = PidParams::parallel(1, kH, 1.0);
  p.output_min.setConstant(-1.0);
  p.output_max.setConstant(1.0);
  Pid pid(p);
  EXPECT_DOUBLE_EQ(pid.update(0.5, 0.0, 0.25), 0.75);
  EXPECT_DOUBLE_EQ(pid.update(0.5, 0.0, 3.0), 1.0);
}

TEST(Pid, OutputRateLimit) {
  PidParams p = PidParams::parallel(1, kH, 100.0);
  p.output_rate_limit.setConstant(50.0);  // 0.5 per sample
  p.output_max.setConstant(1.2);
  Pid pid(p);
  EXPECT_DOUBLE_EQ(pid.update(1.0, 0.0), 0.5);  // from zero after construction/reset
  EXPECT_DOUBLE_EQ(pid.update(1.0, 0.0), 1.0);
  EXPECT_DOUBLE_EQ(pid.update(1.0, 0.0), 1.2);  // the output limit still holds
  EXPECT_DOUBLE_EQ(pid.update(-1.0, 0.0), 0.7);
}

TEST(Pid, ClampStopsIntegratingOnlyWhilePushingIntoTheLimit) {
  PidParams p = PidParams::parallel(1, kH, 0.0, 10.0);
  p.anti_windup = {AntiWindup::kClamp};
  p.output_max.setConstant(0.5);
  Pid pid(p);
  for (int k = 0; k < 100; ++k) pid.update(1.0, 0.0);
  EXPECT_NEAR(pid.integral()[0], 0.5 + 10.0 * kH, 1e-12);  // stops one step past the limit
  pid.update(-1.0, 0.0);  // the error reversed: integrate down right away
  EXPECT_NEAR(pid.integral()[0], 0.5, 1e-12);
}

TEST(Pid, IntegralLimitsAreIndependentOfTheStrategy) {
  PidParams p = PidParams::parallel(1, kH, 0.0, 10.0);
  p.integral_min.setConstant(-0.3);
  p.integral_max.setConstant(0.2);
  Pid pid(p);
  for (int k = 0; k < 100; ++k) pid.update(1.0, 0.0);
  EXPECT_DOUBLE_EQ(pid.integral()[0], 0.2);
  for (int k = 0; k < 100; ++k) pid.update(-1.0, 0.0);
  EXPECT_DOUBLE_EQ(pid.integral()[0], -0.3);
}

TEST(Pid, IntegralIsUnboundedByDefault) {
  Pid pid(PidParams::parallel(1, kH, 0.0, 1.0));
  for (int k = 0; k < 100000; ++k) pid.update(1.0, 0.0);
  EXPECT_NEAR(pid.integral()[0], 1000.0, 1e-6);
}

TEST(Pid, SetGainsDoesNotStepTheOutput) {
  // y ramps at 1/s (velocity 1 for the measured axis), so every D source has settled to a
  // constant; a switch from kp = 2 to 8 without bumpless transfer would add 6 |e| ~ 6 at once.
  for (const auto mode : {DerivativeMode::kFiltered, DerivativeMode::kMovingAverage,
                          DerivativeMode::kMeasured}) {
    PidParams p = PidParams::parallel(1, kH, 2.0, 1.0, 0.1);
    p.tf_s.setConstant(0.02);
    p.derivative = {mode};
    Pid pid(p);
    int k = 0;
    for (; k < 200; ++k) pid.update(1.0, 0.01 * k, 0.0, 1.0);
    const double before = pid.output()[0];
    Eigen::VectorXd kp(1), ki(1), kd(1);
    kp << 8.0;
    ki << 3.0;
    kd << 0.5;
    ASSERT_TRUE(pid.set_gains(kp, ki, kd));
    const double after = pid.update(1.0, 0.01 * k, 0.0, 1.0);
    // What remains is the new gains acting on one sample's change: kp_new * 0.01 + ...
    EXPECT_LT(std::abs(after - before), 0.15) << servoloop::control::to_string(mode);
    EXPECT_DOUBLE_EQ(pid.params().kp[0], 8.0);
  }
}

TEST(Pid, SetGainsWithoutBumplessWouldStep) {
  // The same change without bumpless transfer: proves the test above can fail.
  Pid pid(PidParams::parallel(1, kH, 2.0));
  const double before = pid.update(1.0, 0.0);
  Pid fresh(PidParams::parallel(1, kH, 8.0));
  EXPECT_GT(std::abs(fresh.update(1.0, 0.0) - before), 1.0);
}

TEST(Pid, ManualToAutoIsBumpless) {
  PidParams p = PidParams::parallel(1, kH, 3.0, 2.0, 0.05);
  p.tf_s.setConstant(0.02);
  Pid pid(p);
  for (int k = 0; k < 20; ++k) pid.update(1.0, 0.02 * k);
  ASSERT_TRUE(pid.set_manual(0.7));
  EXPECT_TRUE(pid.manual());
  // Long enough at a constant input for the filtered D to decay to nothing.
  for (int k = 0; k < 100; ++k) EXPECT_DOUBLE_EQ(pid.update(1.0, 0.4), 0.7);
  pid.set_auto();
  EXPECT_FALSE(pid.manual());
  EXPECT_NEAR(pid.update(1.0, 0.4), 0.7, 1e-12);  // the integrator took over the manual value
  EXPECT_GT(std::abs(3.0 * 0.6 - 0.7), 1.0);      // while P alone would have jumped
  EXPECT_FALSE(pid.set_manual(kNan));
  EXPECT_FALSE(pid.manual());
}

TEST(Pid, NonFiniteInputHoldsTheOutputAndKeepsTheState) {
  PidParams p = PidParams::parallel(1, kH, 3.0, 2.0, 0.05);
  p.tf_s.setConstant(0.02);
  Pid clean(p), faulty(p);
  for (int k = 0; k < 400; ++k) {
    const double y = std::sin(0.01 * k);
    const double u = clean.update(1.0, y);
    if (k % 50 == 7) {
      const double held = faulty.output()[0];
      EXPECT_EQ(faulty.update(1.0, kNan), held);
      EXPECT_EQ(faulty.update(kInf, y), held);
      EXPECT_EQ(faulty.update(1.0, y, -kInf), held);
      EXPECT_TRUE(faulty.fault());
    }
    EXPECT_EQ(faulty.update(1.0, y), u) << "k=" << k;  // the bad samples left no trace
  }
  EXPECT_TRUE(faulty.fault());  // latched
  EXPECT_FALSE(clean.fault());
  faulty.reset();
  EXPECT_FALSE(faulty.fault());
}

TEST(Pid, WrongSizesAreAFaultNotACrash) {
  Pid pid(PidParams::parallel(3, kH, 1.0));
  EXPECT_EQ(pid.update(1.0, 0.0), 0.0);  // scalar call on a 3-axis Pid
  EXPECT_TRUE(pid.fault());
  Eigen::VectorXd two = Eigen::VectorXd::Ones(2), three = Eigen::VectorXd::Ones(3);
  pid.reset();
  pid.update(two, three);
  EXPECT_TRUE(pid.fault());
  pid.reset();
  pid.update(three, three, two);
  EXPECT_TRUE(pid.fault());
}

TEST(Pid, AngleWrapTakesTheShortWayAround) {
  PidParams p = pd(1.0, 1.0);
  p.wrap.setConstant(true);
  Pid pid(p);
  const double pi = std::numbers::pi;
  pid.update(pi - 0.1, pi - 0.05);
  // y crosses +pi to -pi + 0.05: a step of 0.1 rad, not -2 pi.
  const double u = pid.update(pi - 0.1, -pi + 0.05);
  EXPECT_NEAR(pid.proportional()[0], -0.15, 1e-12);  // 2 pi - 0.15 wrapped
  EXPECT_NEAR(pid.derivative()[0], -0.1 / kH, 1e-9);
  EXPECT_NEAR(u, -0.15 - 0.1 / kH, 1e-9);
}

TEST(Pid, DeadbandIsAContinuousDeadZoneOnTheError) {
  PidParams p = PidParams::parallel(1, kH, 2.0, 1.0);
  p.deadband.setConstant(0.1);
  Pid pid(p);
  EXPECT_EQ(pid.update(1.0, 0.95), 0.0);
  EXPECT_EQ(pid.integral()[0], 0.0);
  EXPECT_NEAR(pid.update(1.0, 0.7), 2.0 * 0.2, 1e-12);
}

TEST(Pid, VectorAxesAreIndependent) {
  Eigen::VectorXd kp(3), ki(3), kd(3);
  kp << 1.0, 2.0, 3.0;
  ki << 0.0, 1.0, 0.0;
  kd << 0.0, 0.0, 0.5;
  Pid pid(PidParams::parallel(kH, kp, ki, kd));
  Eigen::VectorXd r(3), y(3);
  r << 1.0, 1.0, 1.0;
  y << 0.0, 0.5, 0.0;
  pid.update(r, y);
  y << 0.0, 0.5, 0.1;
  const Eigen::VectorXd& u = pid.update(r, y);
  EXPECT_DOUBLE_EQ(u[0], 1.0);
  EXPECT_DOUBLE_EQ(u[1], 2.0 * 0.5 + 1.0 * kH * 0.5);
  EXPECT_DOUBLE_EQ(u[2], 3.0 * 0.9 - 0.5 * 0.1 / kH);
}

TEST(Pid, FromStandard) {
  const PidParams p = PidParams::from_standard(2, kH, 5.0, 0.5, 0.1, 10.0);
  EXPECT_EQ(p.size(), 2);
  EXPECT_DOUBLE_EQ(p.kp[1], 5.0);
  EXPECT_DOUBLE_EQ(p.ki[1], 10.0);
  EXPECT_DOUBLE_EQ(p.kd[1], 0.5);
  const PidParams pd_only = PidParams::from_standard(1, kH, 5.0, kInf, 0.1);
  EXPECT_EQ(pd_only.ki[0], 0.0);
  EXPECT_THROW(PidParams::from_standard(1, kH, 5.0, 0.0, 0.1), ConfigError);
}

TEST(Pid, AutoTrackingTimeIsTiWithoutD) {
  PidParams p = PidParams::from_standard(1, kH, 2.0, 0.4, 0.0);
  p.anti_windup = {AntiWindup::kBackCalculation};
  EXPECT_DOUBLE_EQ(Pid(p).tt_s()[0], 0.4);
  const PidParams pd_only = PidParams::from_standard(1, kH, 2.0, kInf, 0.1);
  EXPECT_EQ(Pid(pd_only).tt_s()[0], kInf);  // nothing to track without an integrator
}

std::string config_error(const PidParams& p) {
  try {
    Pid pid(p);
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "";
}

TEST(Pid, InvalidParametersAreClearConfigErrors) {
  PidParams p = PidParams::parallel(2, kH, 1.0);
  p.kp[1] = kNan;
  EXPECT_NE(config_error(p).find("kp[1]"), std::string::npos) << config_error(p);
  p = PidParams::parallel(2, kH, 1.0);
  p.ki.resize(3);
  EXPECT_NE(config_error(p).find("ki has 3 entries"), std::string::npos) << config_error(p);
  p = PidParams::parallel(1, kH, 1.0, 0.0, 1.0);
  p.tf_s.setConstant(0.1);
  p.n_filter.setConstant(10.0);
  EXPECT_NE(config_error(p).find("either tf_s or N"), std::string::npos) << config_error(p);
  p = PidParams::parallel(1, kH, 1.0);
  p.output_min.setConstant(1.0);
  p.output_max.setConstant(-1.0);
  EXPECT_NE(config_error(p).find("output_min[0]"), std::string::npos) << config_error(p);
  p = PidParams::parallel(1, kH, 1.0);
  p.tt_s.setConstant(kH / 2);
  EXPECT_NE(config_error(p).find("tt_s[0]"), std::string::npos) << config_error(p);
  p = PidParams::parallel(1, 0.0, 1.0);
  EXPECT_NE(config_error(p).find("dt_s"), std::string::npos) << config_error(p);
  p = PidParams::parallel(1, kH, 1.0);
  p.compat = PidCompat::kSimplePid;
  p.b.setConstant(0.5);
  EXPECT_NE(config_error(p).find("simple_pid"), std::string::npos) << config_error(p);
  EXPECT_THROW(servoloop::control::parse_anti_windup("back-calc"), ConfigError);
  EXPECT_EQ(servoloop::control::parse_derivative_mode("measured"), DerivativeMode::kMeasured);
}

TEST(Pid, SetGainsRejectsBadValuesAndKeepsTheOldOnes) {
  Pid pid(PidParams::parallel(1, kH, 1.0));
  Eigen::VectorXd bad(1), ok(1);
  bad << kNan;
  ok << 1.0;
  EXPECT_FALSE(pid.set_gains(bad, ok, ok));
  EXPECT_EQ(pid.params().kp[0], 1.0);
  EXPECT_FALSE(pid.set_gains(Eigen::VectorXd::Ones(2), ok, ok));
}

}  // namespace
