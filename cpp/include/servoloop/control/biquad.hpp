#pragma once
// Second-order IIR section H(z) = (b0 + b1 z^-1 + b2 z^-2)/(1 + a1 z^-1 + a2 z^-2) in direct
// form II transposed (the form scipy.signal.lfilter uses), with two designs by the bilinear
// transform with prewarping:
//  - Butterworth low-pass, cutoff fc: K = tan(pi fc dt), n = 1 + sqrt2 K + K^2,
//      b = K^2/n (1, 2, 1), a1 = 2 (K^2 - 1)/n, a2 = (1 - sqrt2 K + K^2)/n;
//    poles z = (1 + s)/(1 - s) for the prewarped analog poles s = K exp(+-3 pi i/4), double
//    zero at z = -1, -3 dB exactly at fc (= scipy.signal.butter(2, fc, fs=1/dt)). b0 is taken
//    as (1 + a1 + a2)/4 of the rounded a1, a2, which makes the DC gain 1 to the last bit.
//  - Notch at f0 with quality Q (bandwidth f0/Q between the -3 dB points):
//      w0 = 2 pi f0 dt, beta = tan(w0/(2Q)), g = 1/(1 + beta),
//      b = g (1, -2 cos w0, 1), a1 = -2 g cos w0, a2 = 2 g - 1;
//    zeros on the unit circle at exp(+-i w0), poles at radius sqrt((1-beta)/(1+beta)) and
//    angle acos(g cos w0 / radius); the analog notch is prewarped so that the digital notch
//    has its centre at f0 and its -3 dB edges exactly f0/Q apart (= scipy.signal.iirnotch).
// update() is noexcept and allocation-free.
#include <array>
#include <complex>
#include <cstdint>

namespace servoloop::control {

/// Normalised biquad coefficients (a0 = 1).
struct BiquadCoefficients {
  double b0 = 1.0, b1 = 0.0, b2 = 0.0;  ///< numerator
  double a1 = 0.0, a2 = 0.0;            ///< denominator without the leading 1
};

/// One second-order section on one signal.
class Biquad {
 public:
  /// Any finite coefficients with stable poles (|z| < 1); throws ConfigError otherwise.
  explicit Biquad(const BiquadCoefficients& c);
  /// Butterworth low-pass: 0 < cutoff_hz < 1/(2 dt_s); throws ConfigError otherwise.
  static Biquad butterworth_low_pass(double cutoff_hz, double dt_s);
  /// Notch: 0 < center_hz < 1/(2 dt_s), q > 0; throws ConfigError otherwise.
  static Biquad notch(double center_hz, double q, double dt_s);

  /// One sample; a non-finite x is counted and the output held.
  double update(double x) noexcept;
  /// Steady state at constant input x (output DC gain * x); ignored when not finite.
  void reset(double x = 0.0) noexcept;

  double output() const noexcept { return y_; }
  const BiquadCoefficients& coefficients() const noexcept { return c_; }
  /// Roots of z^2 + a1 z + a2.
  std::array<std::complex<double>, 2> poles() const noexcept;
  /// Roots of b0 z^2 + b1 z + b2 (b0 != 0 in both designs; NaN when b0 = 0).
  std::array<std::complex<double>, 2> zeros() const noexcept;
  /// |H| at frequency f [Hz] for sample period dt_s.
  double magnitude(double frequency_hz, double dt_s) const noexcept;
  std::uint64_t rejected_count() const noexcept { return rejected_; }

 private:
  BiquadCoefficients c_;
  double z1_ = 0.0, z2_ = 0.0, y_ = 0.0;
  std::uint64_t rejected_ = 0;
};

}  // namespace servoloop::control
