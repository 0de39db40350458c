// Trajectory generators against closed forms: S-curve and trapezoid durations worked out by
// hand for each case, the minimum-jerk quintic against Flash & Hogan's polynomial, the
// clamped spline reproducing cubics exactly; every generator respects its limits when
// sampled, is continuous and consistent (finite differences match the derivatives), and
// sample() allocates nothing. Durations against the ruckig package: tests/python.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>
#include <vector>

#include "alloc_counter.hpp"
#include "servoloop/control/cubic_spline_trajectory.hpp"
#include "servoloop/control/jerk_profile.hpp"
#include "servoloop/control/minimum_jerk_trajectory.hpp"
#include "servoloop/control/scurve_trajectory.hpp"
#include "servoloop/control/trapezoidal_trajectory.hpp"
#include "servoloop/core/error.hpp"

namespace {

using servoloop::ConfigError;
using namespace servoloop::control;

constexpr double kTol = 1e-9;
constexpr double kNan = std::numeric_limits<double>::quiet_NaN();

struct Peaks {
  double v = 0.0, a = 0.0, j = 0.0;
};

// Samples densely and returns the peaks; checks that position is the integral of velocity:
// over each step h the trapezoid rule is exact up to h^3 max|j|/12 for smooth motion, plus
// h^2 |da|/4 where the acceleration steps by da (the trapezoidal profile's corners).
Peaks sample_and_check(const Trajectory& tr, int n = 20000) {
  Peaks pk;
  const double t_end = tr.duration(), h = t_end / n;
  for (int i = 0; i <= n; ++i) {
    const TrajectorySample s = tr.sample(t_end * i / n);
    pk.v = std::max(pk.v, std::abs(s.velocity));
    pk.a = std::max(pk.a, std::abs(s.acceleration));
    pk.j = std::max(pk.j, std::abs(s.jerk));
  }
  const double tol = h * h * h * pk.j / 12.0 + h * h * 2.0 * pk.a / 4.0;
  TrajectorySample prev = tr.sample(0.0);
  for (int i = 1; i <= n; ++i) {
    const TrajectorySample s = tr.sample(t_end * i / n);
    EXPECT_NEAR(s.position - prev.position, h * (s.velocity + prev.velocity) / 2.0,
                tol + 1e-12 * (1.0 + std::abs(s.position)))
        << "t = " << t_end * i / n;
    prev = s;
  }
  return pk;
}

// ---- S-curve ---------------------------------------------------------------------------------

TEST(SCurve, DurationsOfEachCaseByHand) {
  // vmax and amax reached: T = D/v + v/a + a/j.
  EXPECT_NEAR(SCurveTrajectory(0, 1, {1, 2, 10}).duration(), 1.0 + 0.5 + 0.2, 1e-15);
  // vmax reached, amax not (v j < a^2): T = D/v + 2 sqrt(v/j).
  EXPECT_NEAR(SCurveTrajectory(0, 10, {1, 5, 2}).duration(), 10.0 + 2.0 * std::sqrt(0.5), 1e-14);
  // amax reached, vmax not: v^2/a + v a/j = D.
  {
    const double a = 1.0, j = 10.0, d = 1.0;
    const double v = (-a * a / j + std::sqrt(a * a * a * a / (j * j) + 4.0 * a * d)) / 2.0;
    const SCurveTrajectory s(0, d, {100, a, j});
    EXPECT_NEAR(s.peak_velocity(), v, 1e-15);
    EXPECT_NEAR(s.duration(), d / v + v / a + a / j, 1e-14);
  }
  // Neither: four jerk phases of cbrt(D / (2 j)).
  EXPECT_NEAR(SCurveTrajectory(0, 0.002, {100, 100, 1}).duration(), 4.0 * std::cbrt(0.001), 1e-15);
  // Backwards is the mirror image.
  const SCurveTrajectory back(3, 1, {1, 2, 10});
  EXPECT_NEAR(back.duration(), 2.0 / 1.0 + 0.5 + 0.2, 1e-15);
  EXPECT_LT(back.sample(1.0).velocity, 0.0);
  EXPECT_EQ(SCurveTrajectory(1, 1, {1, 2, 10}).duration(), 0.0);
}

TEST(SCurve, PhaseStructure) {
  const auto p = SCurveTrajectory(0, 1, {1, 2, 10}).phase_durations();
  EXPECT_NEAR(p[0], 0.2, 1e-15);
  EXPECT_NEAR(p[1], 0.3, 1e-15);
  EXPECT_NEAR(p[3], 1.0 - 1.0 * (0.5 + 0.2), 1e-15);
  EXPECT_EQ(p[0], p[6]);
  EXPECT_EQ(p[1], p[5]);
  const auto tri = SCurveTrajectory(0, 0.002, {100, 100, 1}).phase_durations();
  EXPECT_EQ(tri[1], 0.0);
  EXPECT_EQ(tri[3], 0.0);
  EXPECT_EQ(tri[5], 0.0);
}

TEST(SCurve, SampledLimitsHoldAndTheEndIsExactOverRandomCases) {
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  for (int c = 0; c < 300; ++c) {
    const MotionLimits lim{0.01 + 5.0 * u(rng), 0.01 + 50.0 * u(rng), 0.1 + 1000.0 * u(rng)};
    const double p0 = 10.0 * u(rng) - 5.0, p1 = 10.0 * u(rng) - 5.0;
    const SCurveTrajectory s(p0, p1, lim);
    const Peaks pk = sample_and_check(s, 4000);
    EXPECT_LE(pk.v, lim.max_velocity * (1 + kTol));
    EXPECT_LE(pk.a, lim.max_acceleration * (1 + kTol));
    EXPECT_LE(pk.j, lim.max_jerk * (1 + kTol));
    const auto end = s.sample(s.duration());
    EXPECT_EQ(end.position, p1);
    // The integrated end of the segments is there too (the plan is consistent).
    EXPECT_NEAR(s.profile().end().position, p1, 1e-12 * (1 + std::abs(p1)));
    EXPECT_NEAR(s.profile().end().velocity, 0.0, 1e-12 * lim.max_velocity);
    EXPECT_NEAR(s.profile().end().acceleration, 0.0, 1e-12 * lim.max_acceleration);
  }
}

TEST(SCurve, RejectsBadLimits) {
  EXPECT_THROW(SCurveTrajectory(0, 1, {0, 1, 1}), ConfigError);
  EXPECT_THROW(SCurveTrajectory(0, 1, {1, -1, 1}), ConfigError);
  EXPECT_THROW(SCurveTrajectory(0, 1, {1, 1, std::numeric_limits<double>::infinity()}),
               ConfigError);
  EXPECT_THROW(SCurveTrajectory(kNan, 1, {1, 1, 1}), ConfigError);
}

// ---- general planner -----------------------------------------------------------------------

TEST(PlanTimeOptimal, FromRestItIsTheSCurve) {
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  for (int c = 0; c < 300; ++c) {
    const MotionLimits lim{0.05 + 5.0 * u(rng), 0.05 + 50.0 * u(rng), 0.5 + 1000.0 * u(rng)};
    const double p1 = 10.0 * u(rng) - 5.0;
    const JerkProfile p = plan_time_optimal({0.0, 0.0, 0.0}, p1, lim);
    EXPECT_NEAR(p.duration(), SCurveTrajectory(0.0, p1, lim).duration(), 1e-12) << c;
  }
}

TEST(PlanTimeOptimal, FromMovingStatesItStopsAtTheTargetWithinTheLimits) {
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  for (int c = 0; c < 500; ++c) {
    const MotionLimits lim{0.1 + 3.0 * u(rng), 0.1 + 10.0 * u(rng), 0.5 + 100.0 * u(rng)};
    const MotionState start = project_into_limits(
        {0.0, lim.max_velocity * (2 * u(rng) - 1), lim.max_acceleration * (2 * u(rng) - 1)}, lim);
    const double target = 6.0 * u(rng) - 3.0;
    const JerkProfile p = plan_time_optimal(start, target, lim);
    EXPECT_NEAR(p.end().position, target, 1e-11);
    EXPECT_NEAR(p.end().velocity, 0.0, 1e-11);
    EXPECT_NEAR(p.end().acceleration, 0.0, 1e-11);
    const Peaks pk = sample_and_check(p, 2000);
    EXPECT_LE(pk.v, lim.max_velocity * (1 + kTol)) << c;
    EXPECT_LE(pk.a, lim.max_acceleration * (1 + kTol)) << c;
    EXPECT_LE(pk.j, lim.max_jerk * (1 + kTol)) << c;
  }
}

// ---- trapezoid -------------------------------------------------------------------------------

TEST(Trapezoid, TrapezoidalAndTriangularByHand) {
  const TrapezoidalTrajectory t(0, 2, 1, 2);  // ta = 0.5, cruise 2 - 0.5 = 1.5
  EXPECT_FALSE(t.triangular());
  EXPECT_NEAR(t.duration(), 2.0 / 1.0 + 1.0 / 2.0, 1e-15);
  EXPECT_NEAR(t.sample(0.25).position, 2.0 * 0.25 * 0.25 / 2.0, 1e-15);
  EXPECT_EQ(t.sample(1.0).velocity, 1.0);
  const TrapezoidalTrajectory tri(1, 0.5, 1, 2);  // D = 0.5 < v^2/a = 0.5? equal: boundary
  EXPECT_NEAR(tri.duration(), 2.0 * std::sqrt(0.5 / 2.0), 1e-15);
  const TrapezoidalTrajectory short_move(0, 0.1, 1, 2);
  EXPECT_TRUE(short_move.triangular());
  EXPECT_NEAR(short_move.peak_velocity(), std::sqrt(0.1 * 2.0), 1e-15);
  EXPECT_NEAR(short_move.duration(), 2.0 * std::sqrt(0.1 / 2.0), 1e-15);
  EXPECT_EQ(short_move.sample(10.0).position, 0.1);
  EXPECT_THROW(TrapezoidalTrajectory(0, 1, 0, 1), ConfigError);
}

TEST(Trapezoid, SampledLimitsHold) {
  std::mt19937_64 rng(8);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  for (int c = 0; c < 200; ++c) {
    const double v = 0.01 + 5 * u(rng), a = 0.01 + 50 * u(rng);
    const TrapezoidalTrajectory t(5 * u(rng), -5 * u(rng), v, a);
    const Peaks pk = sample_and_check(t, 4000);
    EXPECT_LE(pk.v, v * (1 + kTol));
    EXPECT_LE(pk.a, a * (1 + kTol));
  }
}

// ---- minimum jerk ----------------------------------------------------------------------------

TEST(MinimumJerk, RestToRestIsFlashHogan) {
  const MinimumJerkTrajectory m({1.0, 0, 0}, {3.0, 0, 0}, 2.0);
  for (double t = 0.0; t <= 2.0; t += 0.01) {
    const double s = t / 2.0;
    EXPECT_NEAR(m.sample(t).position, 1.0 + 2.0 * (10 * std::pow(s, 3) - 15 * std::pow(s, 4) + 6 * std::pow(s, 5)), 1e-14);
    EXPECT_NEAR(m.sample(t).velocity, 2.0 / 2.0 * (30 * s * s - 60 * s * s * s + 30 * s * s * s * s), 1e-13);
  }
}

TEST(MinimumJerk, MeetsGeneralBoundaryStates) {
  const MotionState a{0.3, -1.0, 2.0}, b{-0.7, 0.5, -3.0};
  const MinimumJerkTrajectory m(a, b, 1.3);
  const auto s0 = m.sample(0.0), s1 = m.sample(1.3);
  EXPECT_NEAR(s0.position, a.position, 1e-14);
  EXPECT_NEAR(s0.velocity, a.velocity, 1e-14);
  EXPECT_NEAR(s0.acceleration, a.acceleration, 1e-14);
  EXPECT_NEAR(s1.position, b.position, 1e-13);
  EXPECT_NEAR(s1.velocity, b.velocity, 1e-13);
  EXPECT_NEAR(s1.acceleration, b.acceleration, 1e-12);
  sample_and_check(m);
  EXPECT_THROW(MinimumJerkTrajectory(a, b, 0.0), ConfigError);
}

TEST(MinimumJerk, FromLimitsTouchesTheBindingLimitAndExceedsNone) {
  std::mt19937_64 rng(4);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  for (int c = 0; c < 200; ++c) {
    const MotionLimits lim{0.01 + 5 * u(rng), 0.01 + 50 * u(rng), 0.1 + 1000 * u(rng)};
    const auto m = MinimumJerkTrajectory::from_limits(0.0, 10 * u(rng) - 5, lim);
    const Peaks pk = sample_and_check(m, 20000);
    const double rv = pk.v / lim.max_velocity, ra = pk.a / lim.max_acceleration;
    const double rj = pk.j / lim.max_jerk;
    EXPECT_LE(std::max({rv, ra, rj}), 1 + kTol);
    EXPECT_GT(std::max({rv, ra, rj}), 1 - 1e-6);  // the shortest such duration
  }
  EXPECT_EQ(MinimumJerkTrajectory::from_limits(2, 2, {1, 1, 1}).duration(), 0.0);
  EXPECT_EQ(MinimumJerkTrajectory::from_limits(2, 2, {1, 1, 1}).sample(5).position, 2.0);
}

// ---- cubic spline ----------------------------------------------------------------------------

TEST(CubicSpline, ReproducesACubicExactly) {
  // A clamped spline through samples of a cubic with that cubic's end slopes is the cubic.
  const auto f = [](double t) { return 0.5 - 1.2 * t + 0.7 * t * t - 0.3 * t * t * t; };
  const auto df = [](double t) { return -1.2 + 1.4 * t - 0.9 * t * t; };
  const std::vector<double> t{-1.0, -0.2, 0.5, 0.6, 1.7, 3.0};
  std::vector<double> p;
  for (double ti : t) p.push_back(f(ti));
  const CubicSplineTrajectory s(t, p, df(t.front()), df(t.back()));
  for (double x = -1.0; x <= 3.0; x += 0.01) {
    const auto smp = s.sample(x + 1.0);
    EXPECT_NEAR(smp.position, f(x), 1e-12) << x;
    EXPECT_NEAR(smp.velocity, df(x), 1e-11) << x;
    EXPECT_NEAR(smp.jerk, -1.8, 1e-10) << x;
  }
}

TEST(CubicSpline, InterpolatesIsC2AndHonoursBoundaryVelocities) {
  const std::vector<double> t{0.0, 0.4, 1.0, 1.1, 2.5}, p{0.0, 1.0, -0.5, -0.4, 2.0};
  const CubicSplineTrajectory s(t, p, 0.3, -1.0);
  EXPECT_NEAR(s.duration(), 2.5, 0.0);
  EXPECT_NEAR(s.sample(0.0).velocity, 0.3, 1e-14);
  EXPECT_NEAR(s.sample(2.5).velocity, -1.0, 1e-12);
  for (std::size_t i = 0; i < t.size(); ++i) EXPECT_NEAR(s.sample(t[i]).position, p[i], 1e-13);
  for (std::size_t i = 1; i + 1 < t.size(); ++i) {
    const auto l = s.sample(t[i] - 1e-9), r = s.sample(t[i] + 1e-9);
    EXPECT_NEAR(l.velocity, r.velocity, 1e-7);
    EXPECT_NEAR(l.acceleration, r.acceleration, 1e-6);
  }
  const CubicSplineTrajectory two(std::vector<double>{0, 2}, std::vector<double>{1, 3}, 0, 0);
  EXPECT_NEAR(two.sample(1.0).position, 2.0, 1e-15);
}

TEST(CubicSpline, RejectsBadWaypoints) {
  const std::vector<double> one{0.0}, t{0.0, 1.0, 1.0}, p{0.0, 1.0, 2.0};
  EXPECT_THROW(CubicSplineTrajectory(one, one), ConfigError);
  EXPECT_THROW(CubicSplineTrajectory(t, p), ConfigError);  // not strictly increasing
  EXPECT_THROW(CubicSplineTrajectory(std::vector<double>{0, 1}, p), ConfigError);  // sizes
  EXPECT_THROW(CubicSplineTrajectory(std::vector<double>{0, 1}, std::vector<double>{0, kNan}),
               ConfigError);
}

TEST(Trajectories, SampleAllocatesNothing) {
  const SCurveTrajectory sc(0, 1, {1, 2, 10});
  const TrapezoidalTrajectory tz(0, 1, 1, 2);
  const auto mj = MinimumJerkTrajectory::from_limits(0, 1, {1, 2, 10});
  const CubicSplineTrajectory sp(std::vector<double>{0, 1, 2}, std::vector<double>{0, 1, 0});
  const Trajectory* all[] = {&sc, &tz, &mj, &sp};
  double sink = 0.0;
  servoloop::test::AllocationGuard g;
  for (int k = 0; k < 1000; ++k) {
    for (const Trajectory* tr : all) sink += tr->sample(0.003 * k).position;
    sink += plan_time_optimal({0.0, 0.1, 0.2}, 0.5 + 0.001 * k, {1, 2, 10}).duration();
  }
  EXPECT_EQ(g.count(), 0u);
  EXPECT_TRUE(std::isfinite(sink));
}

}  // namespace
