#include "lti/schur.hpp"

#include <Eigen/Dense>
#include <cmath>

namespace servoloop::lti::detail {

namespace {

// Swaps the adjacent diagonal entries p, p+1 of the upper-triangular T with a 2x2 unitary whose
// first column is the eigenvector of T(p:p+2, p:p+2) for T(p+1, p+1).
void swap_adjacent(CMatrix& T, CMatrix& U, Eigen::Index p) {
  const Complex t11 = T(p, p);
  const Complex t22 = T(p + 1, p + 1);
  Eigen::Vector2cd v(T(p, p + 1), t22 - t11);
  const double nv = v.norm();
  if (nv == 0.0) return;  // equal eigenvalues, already decoupled
  v /= nv;
  Eigen::Matrix2cd Q;
  Q << v(0), -std::conj(v(1)), v(1), std::conj(v(0));
  T.middleRows(p, 2) = Q.adjoint() * T.middleRows(p, 2);
  T.middleCols(p, 2) = T.middleCols(p, 2) * Q;
  U.middleCols(p, 2) = U.middleCols(p, 2) * Q;
  T(p + 1, p) = 0.0;
  T(p, p) = t22;
  T(p + 1, p + 1) = t11;
}

struct ComplexSchurOf {
  CMatrix T, U;
  explicit ComplexSchurOf(const Matrix& A) {
    Eigen::ComplexSchur<CMatrix> cs(A.cast<Complex>());
    T = cs.matrixT();
    U = cs.matrixU();
  }
};

Matrix back_transform(const ComplexSchurOf& s, const CMatrix& Y) {
  const Matrix X = (s.U * Y * s.U.adjoint()).real();
  return 0.5 * (X + X.transpose());
}

}  // namespace

OrderedSchur ordered_schur(const Matrix& M, const std::function<bool(Complex)>& select) {
  ComplexSchurOf s(M);
  OrderedSchur out{std::move(s.T), std::move(s.U), 0};
  const Eigen::Index n = out.T.rows();
  for (Eigen::Index i = 0; i < n; ++i) {
    if (!select(out.T(i, i))) continue;
    for (Eigen::Index p = i; p > out.nselected; --p) swap_adjacent(out.T, out.U, p - 1);
    ++out.nselected;
  }
  return out;
}

Matrix solve_lyapunov_t(const Matrix& A, const Matrix& Q) {
  // With A = U T U^*: T^* Y + Y T = C, C = -U^* Q U, Y = U^* X U, solved column by column.
  const ComplexSchurOf s(A);
  const Eigen::Index n = A.rows();
  const CMatrix C = -(s.U.adjoint() * Q.cast<Complex>() * s.U);
  const CMatrix Tadj = s.T.adjoint();
  CMatrix Y = CMatrix::Zero(n, n);
  for (Eigen::Index j = 0; j < n; ++j) {
    Eigen::VectorXcd rhs = C.col(j) - Y.leftCols(j) * s.T.col(j).head(j);
    CMatrix L = Tadj;
    L.diagonal().array() += s.T(j, j);
    Y.col(j) = L.triangularView<Eigen::Lower>().solve(rhs);
  }
  return back_transform(s, Y);
}

Matrix solve_stein_t(const Matrix& A, const Matrix& Q) {
  // T^* Y T - Y = -C', column j: (T_jj T^* - I) Y_j = -C'_j - T^* W_j, W_j = sum_{l<j} Y_l T_lj.
  const ComplexSchurOf s(A);
  const Eigen::Index n = A.rows();
  const CMatrix C = s.U.adjoint() * Q.cast<Complex>() * s.U;
  const CMatrix Tadj = s.T.adjoint();
  CMatrix Y = CMatrix::Zero(n, n);
  for (Eigen::Index j = 0; j < n; ++j) {
    const Eigen::VectorXcd W = Y.leftCols(j) * s.T.col(j).head(j);
    Eigen::VectorXcd rhs = -C.col(j) - Tadj * W;
    CMatrix L = s.T(j, j) * Tadj;
    L.diagonal().array() -= 1.0;
    Y.col(j) = L.triangularView<Eigen::Lower>().solve(rhs);
  }
  return back_transform(s, Y);
}

}  // namespace servoloop::lti::detail
