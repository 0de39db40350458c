// Saturation, rate limiter and the online jerk-limited setpoint filter: the limits hold over
// seeded random targets, a constant target is reached at rest without overshoot in the
// time-optimal time, bad input is counted and ignored, and no sample allocates.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>

#include "alloc_counter.hpp"
#include "servoloop/control/jerk_limited_filter.hpp"
#include "servoloop/control/limiters.hpp"
#include "servoloop/control/scurve_trajectory.hpp"
#include "servoloop/core/error.hpp"

namespace {

using servoloop::ConfigError;
using servoloop::control::JerkLimitedFilter;
using servoloop::control::MotionLimits;
using servoloop::control::MotionState;
using servoloop::control::RateLimiter;
using servoloop::control::Saturation;
using servoloop::control::SCurveTrajectory;

constexpr double kNan = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kTol = 1e-9;  // relative excess allowed over a limit

TEST(Saturation, ClampsFlagsAndHoldsOnNan) {
  Saturation s(-1.0, 2.0);
  EXPECT_EQ(s.output(), 0.0);
  EXPECT_EQ(s.update(1.5), 1.5);
  EXPECT_FALSE(s.saturated());
  EXPECT_EQ(s.update(3.0), 2.0);
  EXPECT_TRUE(s.saturated());
  EXPECT_EQ(s.update(-7.0), -1.0);
  EXPECT_EQ(s.update(kNan), -1.0);
  EXPECT_EQ(s.rejected_count(), 1u);
  EXPECT_EQ(Saturation(1.0, 3.0).output(), 1.0);  // initial output inside the bounds
  EXPECT_EQ(Saturation(-kInf, kInf).update(1e300), 1e300);
  EXPECT_THROW(Saturation(1.0, -1.0), ConfigError);
  EXPECT_THROW(Saturation(kNan, 1.0), ConfigError);
}

TEST(RateLimiter, RisesAndFallsAtTheirOwnRates) {
  const double dt = 0.01;
  RateLimiter r(2.0, 0.5, dt);
  // Up to 1 at 2 u/s: 50 samples of 0.02.
  int k = 0;
  while (r.output() < 1.0 && k < 1000) {
    const double before = r.output();
    r.update(1.0);
    EXPECT_LE(r.output() - before, 2.0 * dt * (1 + kTol));
    ++k;
  }
  EXPECT_EQ(k, 50);
  EXPECT_EQ(r.output(), 1.0);
  EXPECT_FALSE(r.limited());
  // Down to 0 at 0.5 u/s: 200 samples.
  k = 0;
  while (r.output() > 0.0 && k < 1000) {
    r.update(0.0);
    ++k;
  }
  EXPECT_EQ(k, 200);
  EXPECT_EQ(r.output(), 0.0);
  // Small steps pass unchanged; NaN holds.
  EXPECT_EQ(r.update(0.001), 0.001);
  EXPECT_EQ(r.update(kNan), 0.001);
  EXPECT_EQ(r.rejected_count(), 1u);
  r.reset(5.0);
  EXPECT_EQ(r.output(), 5.0);
  EXPECT_EQ(RateLimiter(kInf, 1.0, dt).update(100.0), 100.0);
  EXPECT_THROW(RateLimiter(0.0, 1.0, dt), ConfigError);
  EXPECT_THROW(RateLimiter(1.0, -1.0, dt), ConfigError);
  EXPECT_THROW(RateLimiter(1.0, 1.0, 0.0), ConfigError);
}

struct Excess {
  double v = 0.0, a = 0.0, j = 0.0;  // worst |x|/limit - 1 seen
};

// Runs the filter over `steps` samples of target(k); checks every sample against the limits.
template <typename Target>
Excess run_and_check(JerkLimitedFilter& f, int steps, Target target) {
  const MotionLimits& lim = f.limits();
  Excess e{-1.0, -1.0, -1.0};
  MotionState prev = f.state();
  for (int k = 0; k < steps; ++k) {
    const auto s = f.update(target(k));
    e.v = std::max(e.v, std::abs(s.velocity) / lim.max_velocity - 1.0);
    e.a = std::max(e.a, std::abs(s.acceleration) / lim.max_acceleration - 1.0);
    const double jerk_fd = (s.acceleration - prev.acceleration) / f.dt_s();
    e.j = std::max(e.j, std::abs(jerk_fd) / lim.max_jerk - 1.0);
    // The mean velocity over the sample, too.
    e.v = std::max(e.v, std::abs(s.position - prev.position) / f.dt_s() / lim.max_velocity - 1.0);
    prev = f.state();
  }
  return e;
}

TEST(JerkLimitedFilter, NeverExceedsItsLimitsOverSeededRandomTargets) {
  std::mt19937_64 rng(20240611);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const auto log_uniform = [&](double lo, double hi) {
    return lo * std::pow(hi / lo, u(rng));
  };
  Excess worst{-1.0, -1.0, -1.0};
  for (int c = 0; c < 200; ++c) {
    const MotionLimits lim{log_uniform(0.05, 10.0), log_uniform(0.1, 100.0),
                           log_uniform(1.0, 5000.0)};
    const double dt = log_uniform(1e-4, 2e-2);
    JerkLimitedFilter f(lim, dt, 0.0);
    // Targets jump at random instants, sometimes every sample (a noisy, moving target).
    double target = 0.0;
    const double scale = lim.max_velocity * 2.0;
    const bool noisy = c % 4 == 0;
    const Excess e = run_and_check(f, 3000, [&](int) {
      if (noisy || u(rng) < 0.01) target = scale * (2.0 * u(rng) - 1.0);
      return target;
    });
    worst.v = std::max(worst.v, e.v);
    worst.a = std::max(worst.a, e.a);
    worst.j = std::max(worst.j, e.j);
  }
  EXPECT_LE(worst.v, kTol);
  EXPECT_LE(worst.a, kTol);
  EXPECT_LE(worst.j, kTol);
  // The limits are reached, i.e. the test exercises them.
  EXPECT_GT(worst.v, -1e-3);
  EXPECT_GT(worst.a, -1e-3);
  EXPECT_GT(worst.j, -1e-3);
}

TEST(JerkLimitedFilter, ReachesAConstantTargetAtRestInTheTimeOptimalTime) {
  std::mt19937_64 rng(99);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  for (int c = 0; c < 100; ++c) {
    const MotionLimits lim{0.2 + 3.0 * u(rng), 0.5 + 20.0 * u(rng), 5.0 + 500.0 * u(rng)};
    const double dt = 0.001;
    const double p0 = 4.0 * u(rng) - 2.0, p1 = 4.0 * u(rng) - 2.0;
    JerkLimitedFilter f(lim, dt, p0);
    const SCurveTrajectory optimal(p0, p1, lim);
    const int expected = static_cast<int>(std::ceil(optimal.duration() / dt - 1e-9));
    int k = 0;
    double overshoot = 0.0;
    while (!(f.state().position == p1 && f.state().velocity == 0.0) && k < 100000) {
      f.update(p1);
      ++k;
      overshoot = std::max(overshoot, (f.state().position - p1) * (p1 > p0 ? 1.0 : -1.0));
      // From rest, the plan is the S-curve itself.
      const auto s = optimal.sample(k * dt);
      ASSERT_NEAR(f.state().position, s.position, 1e-9 * (1.0 + std::abs(p1 - p0)));
      ASSERT_NEAR(f.state().velocity, s.velocity, 1e-9 * lim.max_velocity);
    }
    EXPECT_LE(std::abs(k - expected), 1) << c;
    EXPECT_LE(overshoot, 1e-12);
    EXPECT_EQ(f.time_to_target(), 0.0);
    for (int i = 0; i < 10; ++i) EXPECT_EQ(f.update(p1).position, p1);  // and stays there
  }
}

TEST(JerkLimitedFilter, FollowsARampAndSettlesWhenItStops) {
  const MotionLimits lim{1.0, 4.0, 40.0};
  JerkLimitedFilter f(lim, 0.001);
  // A target moving at 0.5 u/s for 4 s, then stopping at 2.
  const auto target = [](int k) { return std::min(0.5 * k * 0.001, 2.0); };
  const Excess e = run_and_check(f, 8000, target);
  EXPECT_LE(std::max({e.v, e.a, e.j}), kTol);
  EXPECT_EQ(f.state().position, 2.0);
  EXPECT_EQ(f.state().velocity, 0.0);
}

TEST(JerkLimitedFilter, NanTargetsAreCountedAndIgnored) {
  JerkLimitedFilter f({1.0, 2.0, 10.0}, 0.01, 0.0);
  for (int k = 0; k < 20; ++k) f.update(1.0);
  const double before = f.state().position;
  f.update(kNan);
  EXPECT_GT(f.state().position, before);  // still heading for 1
  EXPECT_EQ(f.target(), 1.0);
  EXPECT_EQ(f.rejected_count(), 1u);
}

TEST(JerkLimitedFilter, ResetProjectsIntoTheLimitsAndValidates) {
  JerkLimitedFilter f({1.0, 2.0, 10.0}, 0.01, 0.0);
  EXPECT_TRUE(f.reset(MotionState{0.5, 0.5, 0.0}));
  EXPECT_FALSE(f.reset(MotionState{0.0, 3.0, 5.0}));  // too fast, too much acceleration
  EXPECT_LE(f.state().velocity, 1.0);
  EXPECT_LE(f.state().velocity + f.state().acceleration * std::abs(f.state().acceleration) / 20.0,
            1.0 + 1e-12);
  EXPECT_FALSE(f.reset(MotionState{kNan, 0.0, 0.0}));
  EXPECT_THROW(JerkLimitedFilter({0.0, 1.0, 1.0}, 0.01), ConfigError);
  EXPECT_THROW(JerkLimitedFilter({1.0, 1.0, kInf}, 0.01), ConfigError);
  EXPECT_THROW(JerkLimitedFilter({1.0, 1.0, 1.0}, -0.01), ConfigError);
}

TEST(Limiters, UpdateAllocatesNothing) {
  Saturation s(-1.0, 1.0);
  RateLimiter r(1.0, 2.0, 0.001);
  JerkLimitedFilter f({1.0, 2.0, 10.0}, 0.001);
  double sink = 0.0;
  servoloop::test::AllocationGuard g;
  for (int k = 0; k < 5000; ++k) {
    const double x = std::sin(0.003 * k) * 2.0;
    sink += s.update(x) + r.update(x) + f.update(x).position;  // re-plans every sample
  }
  f.reset(0.0);
  EXPECT_EQ(g.count(), 0u);
  EXPECT_TRUE(std::isfinite(sink));
}

}  // namespace
