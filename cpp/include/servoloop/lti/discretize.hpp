#pragma once
// Continuous-to-discrete conversion (same formulas as scipy.signal.cont2discrete) and the
// discretized process-noise covariance (Van Loan).
#include <optional>
#include <string_view>

#include "servoloop/lti/state_space.hpp"

namespace servoloop::lti {

/// Discretization rule of c2d.
enum class C2dMethod {
  kZoh,           ///< zero-order hold on the input (exact for piecewise-constant u)
  kFoh,           ///< first-order hold (triangle), exact for piecewise-linear u
  kTustin,        ///< bilinear s = 2/T (z-1)/(z+1), optionally prewarped
  kEuler,         ///< forward difference s = (z-1)/T
  kBackwardDiff,  ///< backward difference s = (z-1)/(T z)
};

/// "zoh", "foh", "tustin" (or "bilinear"), "euler", "backward_diff"; ConfigError otherwise.
C2dMethod parse_c2d_method(std::string_view name);

/// Discrete model of the continuous sys with sample time dt [s]. prewarp_rad_s (Tustin only)
/// makes the discrete frequency response match at that frequency [rad/s].
StateSpace c2d(const StateSpace& sys, double dt, C2dMethod method = C2dMethod::kZoh,
               std::optional<double> prewarp_rad_s = {});

/// Matrix exponential e^M (scaling and squaring with Pade approximants).
Matrix expm(const Matrix& M);

/// Ad = e^(A dt) and Qd = integral_0^dt e^(A s) Qc e^(A' s) ds for white process noise of
/// spectral density Qc entering the states (Van Loan 1978).
struct DiscreteNoise {
  Matrix Ad;
  Matrix Qd;
};
DiscreteNoise van_loan(const Matrix& A, const Matrix& Qc, double dt);

}  // namespace servoloop::lti
