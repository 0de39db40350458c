#pragma once
// Exact Jacobians of x' = f(x, u) by forward-mode automatic differentiation (Eigen AutoDiff).
// Include this header only where a model is linearized: it pulls in unsupported/Eigen/AutoDiff.
#include <Eigen/Core>
#include <unsupported/Eigen/AutoDiff>
#include <utility>

#include "servoloop/lti/types.hpp"

namespace servoloop::lti {

/// A = df/dx, B = df/du at (x0, u0), and f0 = f(x0, u0) (zero at an equilibrium), so that
/// f(x, u) ~ f0 + A (x - x0) + B (u - u0).
struct Linearization {
  Matrix A;
  Matrix B;
  Vector f0;
};

/// Scalar type a model must accept to be linearized: value plus gradient over (x, u).
using AutoDiffScalar = Eigen::AutoDiffScalar<Eigen::VectorXd>;
using AutoDiffVector = Eigen::Matrix<AutoDiffScalar, Eigen::Dynamic, 1>;

/// Linearizes f, a callable f(x, u) -> vector that is generic in its scalar type (e.g. a
/// generic lambda `[](const auto& x, const auto& u) { ... }` using `using std::sin;`).
/// Exact to rounding: derivatives are propagated, not differenced.
template <class F>
Linearization linearize(F&& f, const Vector& x0, const Vector& u0) {
  const Eigen::Index n = x0.size();
  const Eigen::Index m = u0.size();
  AutoDiffVector x(n), u(m);
  // AutoDiffScalar's seeding constructor takes int sizes; models have far fewer variables.
  const int nv = static_cast<int>(n + m);
  for (Eigen::Index i = 0; i < n; ++i) x(i) = AutoDiffScalar(x0(i), nv, static_cast<int>(i));
  for (Eigen::Index j = 0; j < m; ++j) u(j) = AutoDiffScalar(u0(j), nv, static_cast<int>(n + j));
  const AutoDiffVector y = std::forward<F>(f)(x, u);
  if (y.size() != n) {
    throw ConfigError("linearize: f(x, u) must return " + std::to_string(n) +
                      " entries (one per state), got " + std::to_string(y.size()));
  }
  Linearization lin{Matrix(n, n), Matrix(n, m), Vector(n)};
  for (Eigen::Index i = 0; i < n; ++i) {
    lin.f0(i) = y(i).value();
    // A constant output has an empty derivative vector: its row stays zero.
    const Eigen::VectorXd& d = y(i).derivatives();
    if (d.size() == n + m) {
      lin.A.row(i) = d.head(n).transpose();
      lin.B.row(i) = d.tail(m).transpose();
    } else {
      lin.A.row(i).setZero();
      lin.B.row(i).setZero();
    }
  }
  return lin;
}

}  // namespace servoloop::lti
