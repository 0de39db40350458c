// First-order low-pass: Tustin or exponential discretization (first_order_low_pass.hpp).
#include "servoloop/control/first_order_low_pass.hpp"

#include <cmath>
#include <numbers>
#include <string>

#include "checks.hpp"

namespace servoloop::control {

LowPassDiscretization parse_low_pass_discretization(std::string_view name) {
  if (name == "tustin") return LowPassDiscretization::kTustin;
  if (name == "exponential") return LowPassDiscretization::kExponential;
  throw ConfigError("low-pass discretization \"" + std::string(name) +
                    "\" is not one of \"tustin\", \"exponential\"");
}

std::string_view to_string(LowPassDiscretization d) noexcept {
  return d == LowPassDiscretization::kTustin ? "tustin" : "exponential";
}

FirstOrderLowPass::FirstOrderLowPass(double cutoff_hz, double dt_s,
                                     LowPassDiscretization discretization)
    : cutoff_hz_(cutoff_hz), dt_s_(dt_s), discretization_(discretization) {
  constexpr const char* kWho = "FirstOrderLowPass";
  detail::require_positive(kWho, "dt_s", dt_s);
  detail::require_positive(kWho, "cutoff_hz", cutoff_hz);
  if (discretization == LowPassDiscretization::kTustin) {
    if (!(cutoff_hz < 0.5 / dt_s)) {
      detail::fail(kWho, "cutoff_hz", cutoff_hz,
                   "must be below the Nyquist frequency 1/(2 dt) = " + std::to_string(0.5 / dt_s) +
                       " Hz");
    }
    const double k = std::tan(std::numbers::pi * cutoff_hz * dt_s);
    a1_ = (k - 1.0) / (k + 1.0);
    b0_ = b1_ = (1.0 + a1_) / 2.0;  // = K/(1+K), and a DC gain of exactly 1 (see biquad)
  } else {
    const double x = -2.0 * std::numbers::pi * cutoff_hz * dt_s;  // -dt/tau
    b0_ = -std::expm1(x);  // alpha, accurate for dt << tau
    b1_ = 0.0;
    a1_ = -std::exp(x);
  }
}

FirstOrderLowPass FirstOrderLowPass::from_cutoff(double cutoff_hz, double dt_s,
                                                 LowPassDiscretization discretization) {
  return FirstOrderLowPass(cutoff_hz, dt_s, discretization);
}

FirstOrderLowPass FirstOrderLowPass::from_time_constant(double tau_s, double dt_s,
                                                        LowPassDiscretization discretization) {
  detail::require_positive("FirstOrderLowPass", "tau_s", tau_s);
  return FirstOrderLowPass(1.0 / (2.0 * std::numbers::pi * tau_s), dt_s, discretization);
}

double FirstOrderLowPass::update(double x) noexcept {
  if (!std::isfinite(x)) {
    ++rejected_;
    return y_;
  }
  // Same operations, in the same order, as direct form II transposed (scipy's lfilter).
  y_ = b0_ * x + (b1_ * x_prev_ - a1_ * y_);
  x_prev_ = x;
  return y_;
}

void FirstOrderLowPass::reset(double x) noexcept {
  if (!std::isfinite(x)) return;
  x_prev_ = x;
  y_ = x;
}

}  // namespace servoloop::control
