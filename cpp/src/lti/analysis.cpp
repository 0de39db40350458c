#include "servoloop/lti/analysis.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <limits>

#include "lti/checks.hpp"

namespace servoloop::lti {

namespace {

constexpr double kEps = std::numeric_limits<double>::epsilon();

void require_pair(const Matrix& A, const Matrix& B, const char* bname) {
  detail::require_square(A, "A");
  detail::require_rows(B, A.rows(), bname, "A");
  detail::require_finite(A, "A");
  detail::require_finite(B, bname);
}

}  // namespace

ComplexVector sorted_eigenvalues(const Matrix& M) {
  detail::require_square(M, "matrix");
  if (M.size() == 0) return ComplexVector(0);
  ComplexVector ev = Eigen::EigenSolver<Matrix>(M, false).eigenvalues();
  std::sort(ev.data(), ev.data() + ev.size(), [](const Complex& a, const Complex& b) {
    return a.real() != b.real() ? a.real() < b.real() : a.imag() < b.imag();
  });
  return ev;
}

Matrix ctrb(const Matrix& A, const Matrix& B) {
  require_pair(A, B, "B");
  const Eigen::Index n = A.rows();
  const Eigen::Index m = B.cols();
  Matrix Q(n, n * m);
  if (n == 0) return Q;
  Q.leftCols(m) = B;
  for (Eigen::Index k = 1; k < n; ++k) Q.middleCols(k * m, m) = A * Q.middleCols((k - 1) * m, m);
  return Q;
}

Matrix obsv(const Matrix& A, const Matrix& C) {
  detail::require_cols(C, A.rows(), "C", "A");
  return ctrb(A.transpose(), C.transpose()).transpose();
}

double default_rank_tolerance(const Matrix& A, const Matrix& B) {
  const double na = A.size() ? A.cwiseAbs().colwise().sum().maxCoeff() : 0.0;
  const double nb = B.size() ? B.cwiseAbs().colwise().sum().maxCoeff() : 0.0;
  return static_cast<double>(std::max<Eigen::Index>(A.rows(), 1)) * kEps *
         std::max({na, nb, 1.0});
}

Staircase controllability_staircase(const Matrix& A, const Matrix& B, double tol) {
  require_pair(A, B, "B");
  if (tol < 0) tol = default_rank_tolerance(A, B);
  const Eigen::Index n = A.rows();
  Staircase s{A, B, Matrix::Identity(n, n), 0};
  // Each pass compresses the block that couples the states found so far to the rest into its
  // row-rank many rows with an orthogonal U (from an SVD); when that block is numerically zero
  // the remaining states cannot be reached.
  Eigen::Index prev = 0;
  while (s.ncontrollable < n) {
    const Eigen::Index k = s.ncontrollable;
    const Matrix block = (k == 0) ? Matrix(s.B) : Matrix(s.A.block(k, prev, n - k, k - prev));
    if (block.cols() == 0) break;
    Eigen::JacobiSVD<Matrix> svd(block, Eigen::ComputeFullU);
    const auto& sv = svd.singularValues();
    Eigen::Index r = 0;
    while (r < sv.size() && sv(r) > tol) ++r;
    if (r == 0) break;
    const Matrix U = svd.matrixU();
    s.A.bottomRows(n - k) = U.transpose() * s.A.bottomRows(n - k);
    s.A.rightCols(n - k) = s.A.rightCols(n - k) * U;
    s.B.bottomRows(n - k) = U.transpose() * s.B.bottomRows(n - k);
    s.Q.rightCols(n - k) = s.Q.rightCols(n - k) * U;
    prev = k;
    s.ncontrollable = k + r;
  }
  // Entries below the staircase are rounding noise at most tol; make the form exact.
  const Eigen::Index nc = s.ncontrollable;
  s.A.bottomLeftCorner(n - nc, nc).setZero();
  s.B.bottomRows(n - nc).setZero();
  return s;
}

ComplexVector uncontrollable_modes(const Matrix& A, const Matrix& B, double tol) {
  const Staircase s = controllability_staircase(A, B, tol);
  const Eigen::Index nu = A.rows() - s.ncontrollable;
  return sorted_eigenvalues(s.A.bottomRightCorner(nu, nu));
}

ComplexVector unobservable_modes(const Matrix& A, const Matrix& C, double tol) {
  detail::require_cols(C, A.rows(), "C", "A");
  return uncontrollable_modes(A.transpose(), C.transpose(), tol);
}

bool is_controllable(const Matrix& A, const Matrix& B, double tol) {
  return controllability_staircase(A, B, tol).ncontrollable == A.rows();
}

bool is_observable(const Matrix& A, const Matrix& C, double tol) {
  detail::require_cols(C, A.rows(), "C", "A");
  return is_controllable(A.transpose(), C.transpose(), tol);
}

bool is_unstable_mode(Complex lambda, bool discrete, double scale) {
  const double guard = 1e3 * kEps * std::max(1.0, scale);
  return discrete ? std::abs(lambda) >= 1.0 - guard : lambda.real() >= -guard;
}

namespace {

bool all_modes_stable(const ComplexVector& modes, bool discrete, double scale) {
  return std::none_of(modes.data(), modes.data() + modes.size(),
                      [&](const Complex& z) { return is_unstable_mode(z, discrete, scale); });
}

}  // namespace

bool is_stabilizable(const Matrix& A, const Matrix& B, bool discrete, double tol) {
  return all_modes_stable(uncontrollable_modes(A, B, tol), discrete, A.norm());
}

bool is_detectable(const Matrix& A, const Matrix& C, bool discrete, double tol) {
  return all_modes_stable(unobservable_modes(A, C, tol), discrete, A.norm());
}

double pbh_margin(const Matrix& A, const Matrix& B, Complex lambda) {
  require_pair(A, B, "B");
  const Eigen::Index n = A.rows();
  Eigen::MatrixXcd M(n, n + B.cols());
  M.leftCols(n) = A.cast<Complex>();
  M.leftCols(n).diagonal().array() -= lambda;
  M.rightCols(B.cols()) = B.cast<Complex>();
  const Eigen::VectorXd sv = Eigen::JacobiSVD<Eigen::MatrixXcd>(M).singularValues();
  const double na = A.size() ? A.cwiseAbs().colwise().sum().maxCoeff() : 0.0;
  const double nb = B.size() ? B.cwiseAbs().colwise().sum().maxCoeff() : 0.0;
  return (sv.size() ? sv(sv.size() - 1) : 0.0) / std::max({na, nb, 1.0});
}

}  // namespace servoloop::lti
