// Biquad sections and their bilinear-transform designs (equations in biquad.hpp).
#include <cmath>
#include <numbers>
#include <string>

#include "servoloop/control/biquad.hpp"
#include "checks.hpp"

namespace servoloop::control {
namespace {

void require_below_nyquist(const char* who, const char* field, double f_hz, double dt_s) {
  detail::require_positive(who, "dt_s", dt_s);
  detail::require_positive(who, field, f_hz);
  if (!(f_hz < 0.5 / dt_s)) {
    detail::fail(who, field, f_hz,
                 "must be below the Nyquist frequency 1/(2 dt) = " + std::to_string(0.5 / dt_s) +
                     " Hz");
  }
}

std::array<std::complex<double>, 2> quadratic_roots(double a, double b, double c) noexcept {
  const std::complex<double> disc = std::sqrt(std::complex<double>(b * b - 4.0 * a * c, 0.0));
  // The root away from cancellation first, the other from the product of roots c/a.
  const std::complex<double> q = -0.5 * (b + (b >= 0.0 ? disc : -disc));
  if (q == 0.0) return {std::complex<double>(0.0), std::complex<double>(0.0)};
  return {q / a, c / q};
}

}  // namespace

Biquad::Biquad(const BiquadCoefficients& c) : c_(c) {
  constexpr const char* kWho = "Biquad";
  detail::require_finite(kWho, "b0", c.b0);
  detail::require_finite(kWho, "b1", c.b1);
  detail::require_finite(kWho, "b2", c.b2);
  detail::require_finite(kWho, "a1", c.a1);
  detail::require_finite(kWho, "a2", c.a2);
  // Jury's conditions for z^2 + a1 z + a2: both roots strictly inside the unit circle.
  if (!(std::abs(c.a2) < 1.0 && std::abs(c.a1) < 1.0 + c.a2)) {
    detail::fail(kWho, "a1", c.a1,
                 "poles must lie inside the unit circle (|a2| < 1 and |a1| < 1 + a2; a2 = " +
                     std::to_string(c.a2) + ")");
  }
}

Biquad Biquad::butterworth_low_pass(double cutoff_hz, double dt_s) {
  require_below_nyquist("Biquad::butterworth_low_pass", "cutoff_hz", cutoff_hz, dt_s);
  const double k = std::tan(std::numbers::pi * cutoff_hz * dt_s);
  const double k2 = k * k, r2k = std::numbers::sqrt2 * k;
  const double n = 1.0 + r2k + k2;
  const double a1 = 2.0 * (k2 - 1.0) / n, a2 = (1.0 - r2k + k2) / n;
  // b0 = K^2/n analytically; taking it from the rounded a1, a2 makes the DC gain 1 to the last
  // bit (1 + a1 + a2 is exact, and ~K^2 small: otherwise their rounding biases it by eps/K^2).
  const double b0 = (1.0 + a1 + a2) / 4.0;
  return Biquad(BiquadCoefficients{b0, 2.0 * b0, b0, a1, a2});
}

Biquad Biquad::notch(double center_hz, double q, double dt_s) {
  constexpr const char* kWho = "Biquad::notch";
  require_below_nyquist(kWho, "center_hz", center_hz, dt_s);
  detail::require_positive(kWho, "q", q);
  const double w0 = 2.0 * std::numbers::pi * center_hz * dt_s;
  if (!(w0 / q < std::numbers::pi)) {
    detail::fail(kWho, "q", q, "the bandwidth center_hz/q must be below the Nyquist frequency");
  }
  const double beta = std::tan(w0 / (2.0 * q));
  const double g = 1.0 / (1.0 + beta);
  const double c = std::cos(w0);
  return Biquad(BiquadCoefficients{g, -2.0 * g * c, g, -2.0 * g * c, 2.0 * g - 1.0});
}

double Biquad::update(double x) noexcept {
  if (!std::isfinite(x)) {
    ++rejected_;
    return y_;
  }
  // Direct form II transposed, operations in scipy.signal.lfilter's order.
  y_ = z1_ + c_.b0 * x;
  z1_ = z2_ + x * c_.b1 - y_ * c_.a1;
  z2_ = x * c_.b2 - y_ * c_.a2;
  return y_;
}

void Biquad::reset(double x) noexcept {
  if (!std::isfinite(x)) return;
  const double dc = (c_.b0 + c_.b1 + c_.b2) / (1.0 + c_.a1 + c_.a2);
  y_ = dc * x;
  z2_ = x * c_.b2 - y_ * c_.a2;
  z1_ = z2_ + x * c_.b1 - y_ * c_.a1;
}

std::array<std::complex<double>, 2> Biquad::poles() const noexcept {
  return quadratic_roots(1.0, c_.a1, c_.a2);
}

std::array<std::complex<double>, 2> Biquad::zeros() const noexcept {
  if (c_.b0 == 0.0) {
    const std::complex<double> nan(std::nan(""), std::nan(""));
    return {nan, nan};
  }
  return quadratic_roots(c_.b0, c_.b1, c_.b2);
}

double Biquad::magnitude(double frequency_hz, double dt_s) const noexcept {
  const std::complex<double> z1 = std::polar(1.0, -2.0 * std::numbers::pi * frequency_hz * dt_s);
  const std::complex<double> z2 = z1 * z1;
  return std::abs((c_.b0 + c_.b1 * z1 + c_.b2 * z2) / (1.0 + c_.a1 * z1 + c_.a2 * z2));
}

}  // namespace servoloop::control
