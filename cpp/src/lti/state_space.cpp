#include "servoloop/lti/state_space.hpp"

#include <Eigen/Dense>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <sstream>

#include "lti/checks.hpp"
#include "servoloop/lti/analysis.hpp"

namespace servoloop::lti {

std::string format_complex(Complex z) {
  std::ostringstream out;
  out.precision(6);
  out << z.real();
  if (z.imag() != 0.0) out << (z.imag() < 0 ? "-" : "+") << std::abs(z.imag()) << "j";
  return out.str();
}

StateSpace::StateSpace(Matrix a, Matrix b, Matrix c, Matrix d, std::optional<double> dt_s)
    : A(std::move(a)), B(std::move(b)), C(std::move(c)), D(std::move(d)), dt(dt_s) {
  detail::require_square(A, "A");
  const Eigen::Index n = A.rows();
  if (B.size() == 0) B = Matrix::Zero(n, 0);
  if (C.size() == 0) C = Matrix::Identity(n, n);
  if (D.size() == 0) D = Matrix::Zero(C.rows(), B.cols());
  detail::require_rows(B, n, "B", "A");
  detail::require_cols(C, n, "C", "A");
  detail::require_shape(D, C.rows(), B.cols(), "D");
  detail::require_finite(A, "A");
  detail::require_finite(B, "B");
  detail::require_finite(C, "C");
  detail::require_finite(D, "D");
  if (dt && !(*dt > 0.0 && std::isfinite(*dt))) {
    throw ConfigError("StateSpace: dt must be a positive sample time [s] or empty (continuous), got " +
                      std::to_string(*dt));
  }
}

ComplexVector poles(const StateSpace& sys) { return sorted_eigenvalues(sys.A); }

bool is_stable(const StateSpace& sys, double margin) {
  const ComplexVector p = poles(sys);
  for (const Complex& z : p) {
    if (sys.is_discrete() ? !(std::abs(z) < 1.0 - margin) : !(z.real() < -margin)) return false;
  }
  return true;
}

namespace {

// The matrix whose kernel holds the states at rest: A (continuous) or A - I (discrete).
Matrix rest_matrix(const StateSpace& sys) {
  Matrix M = sys.A;
  if (sys.is_discrete()) M -= Matrix::Identity(M.rows(), M.cols());
  return M;
}

}  // namespace

Equilibrium equilibrium(const StateSpace& sys, const Vector& u) {
  detail::require_size(u, sys.ninputs(), "u", "B columns");
  const Matrix M = rest_matrix(sys);
  const Vector rhs = -(sys.B * u);
  Eigen::JacobiSVD<Matrix> svd(M, Eigen::ComputeFullU | Eigen::ComputeFullV);
  // NumPy's matrix_rank rule: singular values below max(rows, cols) * eps * sigma_max are zero.
  svd.setThreshold(static_cast<double>(M.rows()) * Eigen::NumTraits<double>::epsilon());
  Equilibrium eq;
  const Eigen::Index rank = svd.rank();
  eq.x = svd.solve(rhs);
  eq.nullspace = svd.matrixV().rightCols(M.cols() - rank);
  const double scale = std::max({1.0, rhs.norm(), M.norm() * eq.x.norm()});
  eq.exists = (M * eq.x - rhs).norm() <= 1e-9 * scale;
  return eq;
}

SetpointResponse setpoint_response(const StateSpace& sys, const Matrix& K, const Vector& x_d) {
  detail::require_shape(K, sys.ninputs(), sys.nstates(), "K");
  detail::require_size(x_d, sys.nstates(), "x_d", "A");
  const Matrix BK = sys.B * K;
  // Continuous: 0 = (A - BK) x + BK x_d.  Discrete: x = (A - BK) x + BK x_d.
  Matrix M = sys.A - BK;
  if (sys.is_discrete()) M -= Matrix::Identity(M.rows(), M.cols());
  Eigen::FullPivLU<Matrix> lu(M);
  if (!lu.isInvertible()) {
    throw DesignError("setpoint_response: the closed loop A - B K has a pole at " +
                      std::string(sys.is_discrete() ? "1" : "0") +
                      ", so no unique steady state exists");
  }
  SetpointResponse r;
  r.x_ss = lu.solve(-(BK * x_d));
  r.error = x_d - r.x_ss;
  return r;
}

Vector feedforward(const StateSpace& sys, const Vector& x_d) {
  detail::require_size(x_d, sys.nstates(), "x_d", "A");
  const Vector rhs = -(rest_matrix(sys) * x_d);
  Eigen::CompleteOrthogonalDecomposition<Matrix> cod(sys.B);
  const Vector u = cod.solve(rhs);
  const double residual = (sys.B * u - rhs).norm();
  if (residual > 1e-9 * std::max(1.0, rhs.norm())) {
    throw DesignError("feedforward: x_d cannot be held at rest by any constant input (residual " +
                      std::to_string(residual) + "); A x_d is not in the range of B");
  }
  return u;
}

}  // namespace servoloop::lti

// The lti library's eigen_assert (cpp/src/core/eigen_checks.hpp): a failed check is a bug in the
// caller's sizes or a forbidden allocation; say where and stop.
namespace servoloop::detail {

void eigen_assert_failed(const char* condition, const char* file, int line) noexcept {
  std::fprintf(stderr, "servoloop lti: Eigen assertion failed: %s (%s:%d)\n", condition, file, line);
  std::abort();
}

}  // namespace servoloop::detail
