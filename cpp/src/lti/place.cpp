#include "servoloop/lti/place.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <vector>

#include "lti/checks.hpp"
#include "servoloop/lti/analysis.hpp"

namespace servoloop::lti {

namespace {

using CMatrix = Eigen::MatrixXcd;

// Poles reordered as: real ones, then (p, conj p) pairs with Im p > 0; ConfigError if a complex
// pole has no conjugate partner.
ComplexVector pair_conjugates(const ComplexVector& poles) {
  std::vector<Complex> rest(poles.data(), poles.data() + poles.size());
  std::vector<Complex> out;
  const double tol = 1e-9;
  for (const Complex& p : rest) {
    if (std::abs(p.imag()) <= tol * std::max(1.0, std::abs(p))) out.emplace_back(p.real(), 0.0);
  }
  std::vector<Complex> upper;
  std::vector<Complex> lower;
  for (const Complex& p : rest) {
    if (std::abs(p.imag()) > tol * std::max(1.0, std::abs(p))) (p.imag() > 0 ? upper : lower).push_back(p);
  }
  for (const Complex& p : upper) {
    auto it = std::min_element(lower.begin(), lower.end(), [&](const Complex& a, const Complex& b) {
      return std::abs(a - std::conj(p)) < std::abs(b - std::conj(p));
    });
    if (it == lower.end() || std::abs(*it - std::conj(p)) > 1e-8 * std::max(1.0, std::abs(p))) {
      throw ConfigError("poles: " + format_complex(p) + " has no conjugate partner; a real gain " +
                        "needs complex poles in conjugate pairs");
    }
    out.push_back(p);
    out.push_back(std::conj(p));
    lower.erase(it);
  }
  if (!lower.empty()) {
    throw ConfigError("poles: " + format_complex(lower.front()) +
                      " has no conjugate partner; a real gain needs complex poles in conjugate pairs");
  }
  return Eigen::Map<ComplexVector>(out.data(), static_cast<Eigen::Index>(out.size()));
}

void require_placeable(const Matrix& A, const Matrix& B, const ComplexVector& poles) {
  detail::require_square(A, "A");
  detail::require_rows(B, A.rows(), "B", "A");
  if (poles.size() != A.rows()) {
    throw ConfigError("poles: need " + std::to_string(A.rows()) + " poles (one per state), got " +
                      std::to_string(poles.size()));
  }
  const ComplexVector modes = uncontrollable_modes(A, B);
  if (modes.size() > 0) {
    throw DesignError("cannot place poles: the mode at " + format_complex(modes(0)) +
                      " is uncontrollable from B");
  }
}

// Orthonormal basis (n x m) of the right nullspace of the (n-m) x n matrix M.
CMatrix nullspace_basis(const CMatrix& M, Eigen::Index n) {
  if (M.rows() == 0) return CMatrix::Identity(n, n);
  Eigen::HouseholderQR<CMatrix> qr(M.adjoint());
  const CMatrix Q = qr.householderQ() * CMatrix::Identity(n, n);
  return Q.rightCols(n - M.rows());
}

// Orthonormal basis of the complement of span(X without the columns listed in skip).
CMatrix complement_of_others(const CMatrix& X, Eigen::Index j, Eigen::Index count) {
  const Eigen::Index n = X.rows();
  CMatrix others(n, n - count);
  others << X.leftCols(j), X.rightCols(n - count - j);
  Eigen::HouseholderQR<CMatrix> qr(others);
  const CMatrix Q = qr.householderQ() * CMatrix::Identity(n, n);
  return Q.rightCols(count);
}

// New eigenvector for a real pole: the projection onto S of the direction orthogonal to all
// other eigenvectors.
Eigen::VectorXcd real_pole_vector(const CMatrix& X, const CMatrix& S, Eigen::Index j) {
  const Eigen::VectorXcd y = complement_of_others(X, j, 1).col(0);
  return S * (S.adjoint() * y);
}

// New eigenvector x for a complex pole whose conjugate partner (column j + 1) must stay
// independent of it: the complement of the other n - 2 columns is closed under conjugation, so it
// has a real orthonormal basis r1, r2; x = P_S (r1 + i r2) is far from its conjugate
// P_conj(S) (r1 - i r2) (a real x would make X singular).
Eigen::VectorXcd complex_pole_vector(const CMatrix& X, const CMatrix& S, Eigen::Index j) {
  const CMatrix Qc = complement_of_others(X, j, 2);
  Matrix reim(X.rows(), 4);
  reim << Qc.real(), Qc.imag();
  Eigen::JacobiSVD<Matrix> svd(reim, Eigen::ComputeThinU);
  const Eigen::VectorXcd y =
      svd.matrixU().col(0).cast<Complex>() + Complex(0, 1) * svd.matrixU().col(1).cast<Complex>();
  return S * (S.adjoint() * y);
}

// Updates the pair (j, j + 1) = (x, conj x) with whichever candidate gives the larger |det X|:
// the plain KNV step (x orthogonal to every other column, its old conjugate included) or the
// real-basis step above (which cannot collapse x onto the real axis).
void update_complex_pair(CMatrix& X, const CMatrix& S, Eigen::Index j) {
  double best = std::abs(X.determinant());
  const Eigen::VectorXcd plain = real_pole_vector(X, S, j);
  const Eigen::VectorXcd split = complex_pole_vector(X, S, j);
  for (const Eigen::VectorXcd* c : {&plain, &split}) {
    const double nc = c->norm();
    if (nc < 1e-12) continue;
    CMatrix Y = X;
    Y.col(j) = *c / nc;
    Y.col(j + 1) = Y.col(j).conjugate();
    const double d = std::abs(Y.determinant());
    if (d > best) {
      best = d;
      X = std::move(Y);
    }
  }
}

}  // namespace

Vector poly(const ComplexVector& roots) {
  const ComplexVector paired = pair_conjugates(roots);
  Eigen::VectorXcd c = Eigen::VectorXcd::Zero(paired.size() + 1);
  c(0) = 1.0;
  for (Eigen::Index k = 0; k < paired.size(); ++k) {
    for (Eigen::Index i = k + 1; i >= 1; --i) c(i) -= paired(k) * c(i - 1);
  }
  return c.real();
}

Matrix acker(const Matrix& A, const Matrix& B, const ComplexVector& poles) {
  if (B.cols() != 1) {
    throw ConfigError("acker: B must have one column (single input), got " + detail::shape(B) +
                      "; use place for several inputs");
  }
  require_placeable(A, B, poles);
  const Eigen::Index n = A.rows();
  const Vector c = poly(poles);
  // phi(A) = A^n + c1 A^(n-1) + ... + cn I by Horner's rule.
  Matrix phi = Matrix::Identity(n, n);
  for (Eigen::Index k = 1; k <= n; ++k) {
    phi = A * phi;
    phi.diagonal().array() += c(k);
  }
  // K = e_n^T ctrb^-1 phi(A): solve ctrb^T w = e_n rather than inverting.
  const Matrix Q = ctrb(A, B);
  Vector e = Vector::Zero(n);
  e(n - 1) = 1.0;
  const Vector w = Q.transpose().fullPivLu().solve(e);
  return w.transpose() * phi;
}

Matrix place(const Matrix& A, const Matrix& B, const ComplexVector& poles_in, int max_iterations) {
  require_placeable(A, B, poles_in);
  const Eigen::Index n = A.rows();
  const Eigen::Index m = B.cols();
  const ComplexVector poles = pair_conjugates(poles_in);

  Eigen::ColPivHouseholderQR<Matrix> bqr(B);
  if (bqr.rank() < m) {
    throw DesignError("place: B has rank " + std::to_string(bqr.rank()) + " < " + std::to_string(m) +
                      " columns; remove the dependent inputs");
  }
  // B = U [Z; 0] with U orthogonal: U0 = first m columns, U1 = the rest.
  Eigen::HouseholderQR<Matrix> hqr(B);
  const Matrix U = hqr.householderQ() * Matrix::Identity(n, n);
  const Matrix Z = U.leftCols(m).transpose() * B;
  const Matrix U1t = U.rightCols(n - m).transpose();

  // S_j: the eigenvectors A - B K may have for pole j form null(U1^T (A - p_j I)), dim m.
  std::vector<CMatrix> S(static_cast<std::size_t>(n));
  std::vector<int> repeat(static_cast<std::size_t>(n), 0);
  CMatrix X(n, n);
  for (Eigen::Index j = 0; j < n; ++j) {
    for (Eigen::Index i = 0; i < j; ++i) {
      if (std::abs(poles(i) - poles(j)) <= 1e-9 * std::max(1.0, std::abs(poles(j)))) ++repeat[j];
    }
    if (repeat[j] >= m) {
      throw DesignError("place: pole " + format_complex(poles(j)) + " repeated " +
                        std::to_string(repeat[j] + 1) + " times, more than rank(B) = " +
                        std::to_string(m) + (m == 1 ? "; use acker for a single input" : ""));
    }
    if (poles(j).imag() < 0) {  // the conjugate partner of pole j - 1
      S[j] = S[j - 1].conjugate();
      X.col(j) = X.col(j - 1).conjugate();
      continue;
    }
    CMatrix M = U1t.cast<Complex>() * A.cast<Complex>();
    M -= poles(j) * U1t.cast<Complex>();
    S[j] = nullspace_basis(M, n);
    X.col(j) = S[j].col(repeat[j]);
    if (poles(j).imag() > 0 && m > 1) {
      // Start complex eigenvectors away from the real axis (see complex_pole_vector).
      X.col(j) += Complex(0, 1) * S[j].col((repeat[j] + 1) % m);
      X.col(j).normalize();
    }
  }

  // KNV method 0: make each eigenvector as orthogonal as its subspace allows to all the others,
  // which maximizes |det X| (X has unit columns) and so the robustness of the placed poles.
  auto is_lower_of_pair = [&](Eigen::Index j) { return poles(j).imag() < 0; };
  if (m > 1) {
    double last_det = std::abs(X.determinant());
    for (int it = 0; it < max_iterations; ++it) {
      for (Eigen::Index j = 0; j < n; ++j) {
        if (is_lower_of_pair(j)) continue;  // follows its partner j - 1
        if (poles(j).imag() > 0) {
          update_complex_pair(X, S[j], j);
          continue;
        }
        Eigen::VectorXcd x = real_pole_vector(X, S[j], j);
        const double nx = x.norm();
        if (nx < 1e-12) continue;
        X.col(j) = x / nx;
      }
      const double det = std::abs(X.determinant());
      if (std::abs(det - last_det) <= 1e-10 * std::max(det, 1e-300)) break;
      last_det = det;
    }
  }
  // A - B K = X diag(p) X^-1 (real, since conjugate poles carry conjugate eigenvectors).
  const Eigen::PartialPivLU<CMatrix> xlu(X);
  const CMatrix Xinv = xlu.inverse();
  const Matrix Acl = (X * poles.asDiagonal() * Xinv).real();
  return Z.fullPivLu().solve(U.leftCols(m).transpose() * (A - Acl));
}

}  // namespace servoloop::lti
