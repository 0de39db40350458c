#pragma once
// Linear time-invariant state-space models and their basic analysis: poles, stability,
// equilibria, and the steady-state error of state feedback at a non-equilibrium setpoint.
#include <optional>

#include "servoloop/lti/types.hpp"

namespace servoloop::lti {

/// x' = A x + B u, y = C x + D u (continuous, dt empty) or x[k+1] = A x[k] + B u[k] (discrete,
/// sample time dt [s]). Dimensions are checked at construction (ConfigError names the matrix).
struct StateSpace {
  Matrix A, B, C, D;
  std::optional<double> dt;  ///< sample time [s]; empty for a continuous-time model

  /// C defaults to the identity (full-state output) and D to zero when given empty.
  StateSpace(Matrix a, Matrix b, Matrix c = {}, Matrix d = {}, std::optional<double> dt_s = {});

  bool is_discrete() const noexcept { return dt.has_value(); }
  Eigen::Index nstates() const noexcept { return A.rows(); }
  Eigen::Index ninputs() const noexcept { return B.cols(); }
  Eigen::Index noutputs() const noexcept { return C.rows(); }
};

/// Eigenvalues of A, sorted by real part then imaginary part [1/s, or dimensionless for discrete].
ComplexVector poles(const StateSpace& sys);

/// Asymptotic stability with a margin: max Re(p) < -margin [1/s] (continuous) or
/// max |p| < 1 - margin (discrete).
bool is_stable(const StateSpace& sys, double margin = 0.0);

/// The set of equilibria for a constant input u: x_p + span(nullspace). `exists` is false when
/// no state is at rest for this u (then x_p is the least-squares point).
struct Equilibrium {
  Vector x;            ///< one equilibrium (minimum norm)
  Matrix nullspace;    ///< orthonormal basis of all other directions at rest (n x k, k >= 0)
  bool exists = true;  ///< false when A x + B u = 0 (or x = A x + B u) has no solution
};

/// All equilibria of sys for the constant input u (rank decided by SVD with tolerance).
Equilibrium equilibrium(const StateSpace& sys, const Vector& u);

/// Where u = K (x_d - x) leaves the state at rest, and the error that remains (Problem 3).
struct SetpointResponse {
  Vector x_ss;   ///< steady state of the closed loop
  Vector error;  ///< x_d - x_ss (zero only when x_d is an equilibrium for u = 0)
};

/// Steady state of x' = A x + B K (x_d - x) for a constant setpoint x_d; requires A - B K
/// nonsingular (DesignError otherwise).
SetpointResponse setpoint_response(const StateSpace& sys, const Matrix& K, const Vector& x_d);

/// The constant input u_ff with A x_d + B u_ff = 0 (x_d = A x_d + B u_ff discrete), so that
/// u = u_ff + K (x_d - x) holds x_d with zero error; DesignError when x_d cannot be held at rest.
Vector feedforward(const StateSpace& sys, const Vector& x_d);

}  // namespace servoloop::lti
