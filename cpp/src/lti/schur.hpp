#pragma once
// Private numerical kernels: ordered complex Schur form and Lyapunov/Stein solvers on it.
#include <Eigen/Core>
#include <functional>

#include "servoloop/lti/types.hpp"

namespace servoloop::lti::detail {

using CMatrix = Eigen::MatrixXcd;

/// M = U T U^* with the eigenvalues for which select() holds first on the diagonal of T.
struct OrderedSchur {
  CMatrix T;
  CMatrix U;
  Eigen::Index nselected = 0;
};

/// Complex Schur form of a real square M, reordered by adjacent Givens swaps (as LAPACK ztrexc).
OrderedSchur ordered_schur(const Matrix& M, const std::function<bool(Complex)>& select);

/// X with A' X + X A + Q = 0 (Bartels-Stewart on the complex Schur form of A).
Matrix solve_lyapunov_t(const Matrix& A, const Matrix& Q);
/// X with A' X A - X + Q = 0.
Matrix solve_stein_t(const Matrix& A, const Matrix& Q);

}  // namespace servoloop::lti::detail
