#pragma once
// First-order low-pass y' = (x - y)/tau, tau = 1/(2 pi fc), in one of two discretizations:
//  - kTustin: bilinear transform prewarped at fc, K = tan(pi fc dt):
//      y_k = b0 (x_k + x_k-1) - a1 y_k-1, b0 = K/(1+K) (as (1 + a1)/2), a1 = (K-1)/(K+1);
//    pole z = (1-K)/(1+K), zero z = -1, digital -3 dB cutoff exactly fc (= scipy butter(1, fc)).
//  - kExponential: matched pole, the exponential moving average
//      y_k = y_k-1 + alpha (x_k - y_k-1), alpha = 1 - exp(-dt/tau);
//    pole z = exp(-dt/tau); the step response at sample k equals the continuous one at
//    (k+1) dt; -3 dB where cos(w) = (1 + p^2 - 2 alpha^2)/(2 p), p = 1 - alpha (near fc for
//    fc dt << 1).
// DC gain 1 in both. update() is noexcept and allocation-free.
#include <array>
#include <cstdint>
#include <string_view>

namespace servoloop::control {

/// How the continuous first-order filter is discretized.
enum class LowPassDiscretization : std::uint8_t {
  kTustin,       ///< bilinear, prewarped: exact -3 dB at the cutoff
  kExponential,  ///< matched pole exp(-dt/tau): the exponential moving average
};

/// "tustin" or "exponential"; throws ConfigError naming the accepted spellings otherwise.
LowPassDiscretization parse_low_pass_discretization(std::string_view name);
/// The spelling parse_low_pass_discretization() accepts.
std::string_view to_string(LowPassDiscretization d) noexcept;

/// First-order low-pass on one signal.
class FirstOrderLowPass {
 public:
  /// cutoff_hz > 0 and (Tustin) below the Nyquist frequency 1/(2 dt); dt_s > 0; throws
  /// ConfigError otherwise.
  static FirstOrderLowPass from_cutoff(
      double cutoff_hz, double dt_s,
      LowPassDiscretization discretization = LowPassDiscretization::kTustin);
  /// Time constant tau [s] > 0, i.e. cutoff 1/(2 pi tau).
  static FirstOrderLowPass from_time_constant(
      double tau_s, double dt_s,
      LowPassDiscretization discretization = LowPassDiscretization::kTustin);

  /// One sample; a non-finite x is counted and the output held.
  double update(double x) noexcept;
  /// Steady state at input x (output x); ignored when not finite.
  void reset(double x = 0.0) noexcept;

  double output() const noexcept { return y_; }
  /// Discrete pole (|pole| < 1).
  double pole() const noexcept { return -a1_; }
  /// Transfer function (b0 + b1 z^-1)/(1 + a1 z^-1) as {b0, b1, a1}.
  std::array<double, 3> coefficients() const noexcept { return {b0_, b1_, a1_}; }
  double cutoff_hz() const noexcept { return cutoff_hz_; }
  double dt_s() const noexcept { return dt_s_; }
  LowPassDiscretization discretization() const noexcept { return discretization_; }
  std::uint64_t rejected_count() const noexcept { return rejected_; }

 private:
  FirstOrderLowPass(double cutoff_hz, double dt_s, LowPassDiscretization discretization);
  double b0_ = 0.0, b1_ = 0.0, a1_ = 0.0;
  double cutoff_hz_, dt_s_;
  LowPassDiscretization discretization_;
  double x_prev_ = 0.0, y_ = 0.0;
  std::uint64_t rejected_ = 0;
};

}  // namespace servoloop::control
