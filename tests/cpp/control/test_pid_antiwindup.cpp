// The anti-windup scenario of Astrom & Wittenmark (Computer-Controlled Systems, PID section):
// plant 1/(s+1) sampled exactly (zero-order hold) with h = 0.01, actuator limited to +-1.2,
// K = 5, Ti = 0.5, Td = 0.1, N = 10, b = 1, c = 0, unit setpoint step. The book's figures: about
// 19 % overshoot without anti-windup, about 1.1 % with back-calculation (Tt = sqrt(Ti Td)),
// settled within 2 % in under 1.8 s. Also checks the step against the listing transcribed here.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>
#include <vector>

#include "servoloop/control/pid.hpp"

namespace {

using servoloop::control::AntiWindup;
using servoloop::control::Pid;
using servoloop::control::PidParams;

constexpr double kH = 0.01, kK = 5.0, kTi = 0.5, kTd = 0.1, kN = 10.0, kUmax = 1.2;

PidParams scenario(AntiWindup aw) {
  PidParams p = PidParams::from_standard(1, kH, kK, kTi, kTd, kN);
  p.anti_windup = {aw};
  p.output_min.setConstant(-kUmax);
  p.output_max.setConstant(kUmax);
  return p;
}

struct Response {
  double overshoot_pct = 0.0;
  double settling_s = 0.0;  // first time after which |y - 1| <= 2 % for good
};

Response step_response(AntiWindup aw, double duration_s = 10.0) {
  Pid pid(scenario(aw));
  const double a = std::exp(-kH), b = 1.0 - std::exp(-kH);  // exact ZOH of 1/(s+1)
  double x = 0.0;
  std::vector<double> ys;
  const auto steps = static_cast<int>(std::lround(duration_s / kH));
  for (int k = 0; k <= steps; ++k) {
    const double y = x;
    const double u = pid.update(1.0, y);
    ys.push_back(y);
    x = a * x + b * u;
  }
  Response out;
  out.overshoot_pct = (*std::max_element(ys.begin(), ys.end()) - 1.0) * 100.0;
  std::size_t last_out = 0;
  for (std::size_t k = 0; k < ys.size(); ++k) {
    if (std::abs(ys[k] - 1.0) > 0.02) last_out = k;
  }
  out.settling_s = static_cast<double>(last_out + 1) * kH;
  return out;
}

TEST(PidAntiWindup, NoAntiWindupOvershootsAbout19Percent) {
  const Response r = step_response(AntiWindup::kNone);
  std::printf("none: overshoot %.3f %%, 2%% settling %.2f s\n", r.overshoot_pct, r.settling_s);
  EXPECT_NEAR(r.overshoot_pct, 19.0, 0.6);
  EXPECT_GT(r.settling_s, 3.0);  // the wound-up integrator takes seconds to unwind
}

TEST(PidAntiWindup, BackCalculationOvershootsAbout1PercentAndSettlesBefore1_8s) {
  const Response r = step_response(AntiWindup::kBackCalculation);
  std::printf("back_calculation: overshoot %.3f %%, 2%% settling %.2f s\n", r.overshoot_pct,
              r.settling_s);
  EXPECT_NEAR(r.overshoot_pct, 1.1, 0.2);
  EXPECT_LT(r.settling_s, 1.8);
}

TEST(PidAntiWindup, ClampBeatsNoAntiWindup) {
  const Response r = step_response(AntiWindup::kClamp);
  std::printf("clamp: overshoot %.3f %%, 2%% settling %.2f s\n", r.overshoot_pct, r.settling_s);
  EXPECT_LT(r.overshoot_pct, 2.0);
  EXPECT_LT(r.settling_s, 2.5);
}

TEST(PidAntiWindup, AutoTrackingTimeIsSqrtTiTd) {
  const Pid pid(scenario(AntiWindup::kBackCalculation));
  EXPECT_NEAR(pid.tt_s()[0], std::sqrt(kTi * kTd), 1e-15);
  EXPECT_NEAR(pid.tf_s()[0], kTd / kN, 1e-15);
}

// The PID listing as printed (coefficients in K, Ti, Td, N, b, Tt), setpoint weight b, with
// actuator saturation; our Pid must follow it sample for sample.
struct ListingPid {
  double bi = kK * kH / kTi, ad = kTd / (kTd + kN * kH), bd = kK * kN * ad, a0 = kH / std::sqrt(kTi * kTd);
  double b = 0.6;
  double I = 0.0, D = 0.0, yold = 0.0;
  bool first = true;
  double step(double ysp, double y) {
    if (first) yold = y;
    first = false;
    const double P = kK * (b * ysp - y);
    D = ad * D - bd * (y - yold);
    const double v = P + I + D;
    const double u = std::clamp(v, -kUmax, kUmax);
    I = I + bi * (ysp - y) + a0 * (u - v);
    yold = y;
    return u;
  }
};

TEST(PidAntiWindup, FollowsTheListingSampleForSample) {
  PidParams p = scenario(AntiWindup::kBackCalculation);
  p.b.setConstant(0.6);
  Pid pid(p);
  ListingPid ref;
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> noise(-0.05, 0.05);
  const double a = std::exp(-kH), bz = 1.0 - std::exp(-kH);
  double x = 0.0, worst = 0.0;
  for (int k = 0; k < 20000; ++k) {
    const double r = (k / 500) % 2 == 0 ? 1.0 : -0.7;  // repeated steps into both limits
    const double y = x + noise(rng);
    const double u = pid.update(r, y);
    worst = std::max(worst, std::abs(u - ref.step(r, y)));
    x = a * x + bz * u;
  }
  EXPECT_LT(worst, 1e-12);
}

}  // namespace
