// Filters against their definitions: cutoffs and poles from the analog prototypes, the
// exponential low-pass against the continuous step response, the moving average against a
// direct mean, steady-state resets, bad input, and no allocation per sample. (Bit-level
// agreement with scipy.signal's designs and lfilter is in tests/python/test_filters.py.)
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <complex>
#include <deque>
#include <limits>
#include <numbers>
#include <numeric>
#include <random>

#include "alloc_counter.hpp"
#include "servoloop/control/filters.hpp"
#include "servoloop/core/error.hpp"

namespace {

using servoloop::ConfigError;
using servoloop::control::Biquad;
using servoloop::control::BiquadCoefficients;
using servoloop::control::FirstOrderLowPass;
using servoloop::control::LowPassDiscretization;
using servoloop::control::MovingAverage;

constexpr double kPi = std::numbers::pi;
constexpr double kNan = std::numeric_limits<double>::quiet_NaN();
constexpr double kDt = 0.001;

// |H(e^jw)| of (b0 + b1 z^-1)/(1 + a1 z^-1).
double first_order_gain(const std::array<double, 3>& c, double f_hz) {
  const std::complex<double> z1 = std::polar(1.0, -2.0 * kPi * f_hz * kDt);
  return std::abs((c[0] + c[1] * z1) / (1.0 + c[2] * z1));
}

// Frequency in (lo, hi) where gain(f) crosses level, by bisection (gain monotone there).
template <typename Gain>
double crossing(Gain gain, double level, double lo, double hi) {
  const bool rising = gain(hi) > gain(lo);
  for (int i = 0; i < 200; ++i) {
    const double mid = 0.5 * (lo + hi);
    ((gain(mid) < level) == rising ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

TEST(FirstOrderLowPass, TustinCutoffIsExactlyMinus3dB) {
  for (double fc : {0.5, 10.0, 100.0, 400.0}) {
    const auto f = FirstOrderLowPass::from_cutoff(fc, kDt);
    const double k = std::tan(kPi * fc * kDt);
    // b0 is set from the rounded a1 for unit DC gain; a1's round-off then shows at fc, by 1/K.
    EXPECT_NEAR(first_order_gain(f.coefficients(), fc), std::sqrt(0.5), 1e-14 + 1e-15 / k) << fc;
    EXPECT_NEAR(first_order_gain(f.coefficients(), 0.0), 1.0, 1e-15);
    // Pole of the bilinear map z = (1 + s)/(1 - s) of the prewarped analog pole s = -K.
    EXPECT_NEAR(f.pole(), (1.0 - k) / (1.0 + k), 1e-15);
  }
}

TEST(FirstOrderLowPass, ExponentialStepResponseSamplesTheContinuousOne) {
  const double tau = 0.05;
  auto f = FirstOrderLowPass::from_time_constant(tau, kDt, LowPassDiscretization::kExponential);
  EXPECT_NEAR(f.pole(), std::exp(-kDt / tau), 1e-15);
  for (int k = 0; k < 500; ++k) {
    const double y = f.update(1.0);
    EXPECT_NEAR(y, 1.0 - std::exp(-(k + 1) * kDt / tau), 1e-13) << k;
  }
  // Its -3 dB frequency is the documented closed form.
  const double p = f.pole(), alpha = 1.0 - p;
  const double w = std::acos((1.0 + p * p - 2.0 * alpha * alpha) / (2.0 * p));
  EXPECT_NEAR(first_order_gain(f.coefficients(), w / (2.0 * kPi * kDt)), std::sqrt(0.5), 1e-12);
}

TEST(FirstOrderLowPass, ResetIsSteadyStateAndNanIsIgnored) {
  for (auto d : {LowPassDiscretization::kTustin, LowPassDiscretization::kExponential}) {
    auto f = FirstOrderLowPass::from_cutoff(20.0, kDt, d);
    f.reset(3.5);
    EXPECT_DOUBLE_EQ(f.update(3.5), 3.5);
    const double y = f.update(4.0);
    EXPECT_EQ(f.update(kNan), y);
    EXPECT_EQ(f.update(std::numeric_limits<double>::infinity()), y);
    EXPECT_EQ(f.rejected_count(), 2u);
    EXPECT_GT(f.update(4.0), y);  // state intact, still rising towards 4
  }
}

TEST(FirstOrderLowPass, RejectsBadParameters) {
  EXPECT_THROW(FirstOrderLowPass::from_cutoff(0.0, kDt), ConfigError);
  EXPECT_THROW(FirstOrderLowPass::from_cutoff(500.0, kDt), ConfigError);  // Nyquist
  EXPECT_THROW(FirstOrderLowPass::from_cutoff(10.0, 0.0), ConfigError);
  EXPECT_THROW(FirstOrderLowPass::from_time_constant(-1.0, kDt), ConfigError);
  EXPECT_THROW(FirstOrderLowPass::from_cutoff(kNan, kDt), ConfigError);
}

TEST(MovingAverage, EqualsTheDirectMeanWithoutDriftOverLongRuns) {
  std::mt19937_64 rng(7);
  std::normal_distribution<double> noise(0.0, 1.0);
  for (std::size_t n : {1u, 3u, 10u, 257u}) {
    MovingAverage f(n);
    std::deque<double> window(n, 0.0);
    double worst = 0.0;
    for (int k = 0; k < 200000; ++k) {
      const double x = 1000.0 + 50.0 * noise(rng);  // offset: the case that drifts naively
      window.pop_front();
      window.push_back(x);
      const double direct = std::accumulate(window.begin(), window.end(), 0.0) / static_cast<double>(n);
      worst = std::max(worst, std::abs(f.update(x) - direct));
    }
    EXPECT_LT(worst, 1e-10) << n;  // the direct sum itself has ~n eps * 1000 error
  }
}

TEST(MovingAverage, ResetFillsWindowAndNanIsNotEntered) {
  MovingAverage f(3);
  f.reset(2.0);
  EXPECT_DOUBLE_EQ(f.update(2.0), 2.0);
  EXPECT_DOUBLE_EQ(f.update(5.0), 3.0);
  EXPECT_DOUBLE_EQ(f.update(kNan), 3.0);
  EXPECT_DOUBLE_EQ(f.update(5.0), 4.0);  // window {2, 5, 5}: the NaN took no slot
  EXPECT_EQ(f.rejected_count(), 1u);
  EXPECT_THROW(MovingAverage(0), ConfigError);
  EXPECT_THROW(MovingAverage(MovingAverage::kMaxWindow + 1), ConfigError);
}

TEST(Biquad, ButterworthCutoffGainAndPoles) {
  for (double fc : {1.0, 50.0, 200.0, 450.0}) {
    const auto f = Biquad::butterworth_low_pass(fc, kDt);
    const double k = std::tan(kPi * fc * kDt);
    // 1 + a1 + a2 is of order K^2: b0 taken from it keeps the DC gain at 1 exactly, and the
    // round-off of a1, a2 shows at fc instead, magnified by 1/K^2.
    EXPECT_NEAR(f.magnitude(fc, kDt), std::sqrt(0.5), 1e-14 + 1e-15 / (k * k)) << fc;
    EXPECT_NEAR(f.magnitude(0.0, kDt), 1.0, 1e-15);
    EXPECT_NEAR(f.magnitude(0.5 / kDt, kDt), 0.0, 1e-12);  // double zero at z = -1
    // Bilinear images of the prewarped analog Butterworth poles K exp(+-3 pi i / 4).
    const std::complex<double> s = k * std::polar(1.0, 3.0 * kPi / 4.0);
    const std::complex<double> z = (1.0 + s) / (1.0 - s);
    auto poles = f.poles();
    std::sort(poles.begin(), poles.end(), [](auto a, auto b) { return a.imag() < b.imag(); });
    EXPECT_NEAR(std::abs(poles[1] - z), 0.0, 1e-13);
    EXPECT_NEAR(std::abs(poles[0] - std::conj(z)), 0.0, 1e-13);
    // Maximally flat: the gain falls monotonically.
    double prev = 2.0;
    for (double f_hz = 0.0; f_hz < 0.5 / kDt; f_hz += 1.0) {
      const double g = f.magnitude(f_hz, kDt);
      EXPECT_LE(g, prev + 1e-15);
      prev = g;
    }
  }
}

TEST(Biquad, NotchCentreAndBandEdges) {
  for (const auto& [f0, q] : {std::pair{50.0, 10.0}, {120.0, 2.0}, {300.0, 30.0}, {10.0, 0.7}}) {
    const auto f = Biquad::notch(f0, q, kDt);
    EXPECT_NEAR(f.magnitude(f0, kDt), 0.0, 1e-12);
    EXPECT_NEAR(f.magnitude(0.0, kDt), 1.0, 1e-13);
    EXPECT_NEAR(f.magnitude(0.5 / kDt, kDt), 1.0, 1e-13);
    const auto gain = [&](double fr) { return f.magnitude(fr, kDt); };
    const double lo = crossing(gain, std::sqrt(0.5), 0.0, f0);
    const double hi = crossing(gain, std::sqrt(0.5), f0, 0.5 / kDt);
    EXPECT_NEAR(hi - lo, f0 / q, 1e-9 * f0) << f0 << " " << q;
    for (const auto& z : f.zeros()) EXPECT_NEAR(std::abs(z), 1.0, 1e-13);
    for (const auto& p : f.poles()) EXPECT_LT(std::abs(p), 1.0);
  }
}

TEST(Biquad, NotchRemovesItsToneAndPassesOthers) {
  auto f = Biquad::notch(50.0, 5.0, kDt);
  double tail_in = 0.0, tail_out = 0.0;
  for (int k = 0; k < 20000; ++k) {
    const double t = k * kDt;
    const double y = f.update(std::sin(2 * kPi * 50.0 * t) + std::sin(2 * kPi * 5.0 * t));
    if (k > 10000) {
      tail_in = std::max(tail_in, std::abs(y - std::sin(2 * kPi * 5.0 * t)));
      tail_out = std::max(tail_out, std::abs(y));
    }
  }
  EXPECT_LT(tail_in, 0.05);   // the 5 Hz passes (a small phase shift only)
  EXPECT_GT(tail_out, 0.95);  // and is still there
}

TEST(Biquad, ResetSteadyStateNanAndValidation) {
  auto f = Biquad::butterworth_low_pass(30.0, kDt);
  f.reset(-2.0);
  for (int k = 0; k < 10; ++k) EXPECT_NEAR(f.update(-2.0), -2.0, 1e-14);
  const double y = f.update(1.0);
  EXPECT_EQ(f.update(kNan), y);
  EXPECT_EQ(f.rejected_count(), 1u);
  EXPECT_THROW(Biquad::butterworth_low_pass(500.0, kDt), ConfigError);
  EXPECT_THROW(Biquad::notch(100.0, 0.0, kDt), ConfigError);
  EXPECT_THROW(Biquad::notch(400.0, 0.5, kDt), ConfigError);  // band beyond Nyquist
  EXPECT_THROW(Biquad(BiquadCoefficients{1.0, 0.0, 0.0, 0.0, 1.0}), ConfigError);  // |p| = 1
  EXPECT_THROW(Biquad(BiquadCoefficients{1.0, 0.0, 0.0, -2.1, 1.2}), ConfigError);
}

TEST(Filters, UpdateAllocatesNothing) {
  auto lp = FirstOrderLowPass::from_cutoff(10.0, kDt);
  MovingAverage ma(64);
  auto bw = Biquad::butterworth_low_pass(10.0, kDt);
  auto nt = Biquad::notch(50.0, 4.0, kDt);
  double sink = 0.0;
  servoloop::test::AllocationGuard g;
  for (int k = 0; k < 10000; ++k) {
    const double x = std::sin(0.01 * k);
    sink += lp.update(x) + ma.update(x) + bw.update(x) + nt.update(x);
  }
  lp.reset(1.0);
  ma.reset(1.0);
  bw.reset(1.0);
  EXPECT_EQ(g.count(), 0u);
  EXPECT_TRUE(std::isfinite(sink));
}

}  // namespace
