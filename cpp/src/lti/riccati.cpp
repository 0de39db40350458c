#include "servoloop/lti/riccati.hpp"

#include <Eigen/Dense>
#include <cmath>
#include <limits>

#include "lti/checks.hpp"
#include "lti/schur.hpp"
#include "servoloop/lti/analysis.hpp"

namespace servoloop::lti {

namespace {

constexpr double kEps = std::numeric_limits<double>::epsilon();
constexpr int kNewtonSteps = 10;
constexpr int kMaxDoublings = 100;

Matrix symmetric(const Matrix& X) { return 0.5 * (X + X.transpose()); }

// The problem with the cross term folded into A and Q: A - B R^-1 N', Q - N R^-1 N', and the
// factored R used by every later step.
struct Reduced {
  Matrix A, B, Q, R, G;  // G = B R^-1 B'
  Eigen::LLT<Matrix> Rllt;
};

Reduced reduce(const Matrix& A, const Matrix& B, const Matrix& Q, const Matrix& R, const Matrix& N,
               const char* who) {
  detail::require_square(A, "A");
  detail::require_rows(B, A.rows(), "B", "A");
  detail::require_finite(A, "A");
  detail::require_finite(B, "B");
  detail::require_shape(Q, A.rows(), A.rows(), "Q");
  detail::require_shape(R, B.cols(), B.cols(), "R");
  detail::require_symmetric(Q, "Q");
  detail::require_symmetric(R, "R");
  Reduced p{A, B, symmetric(Q), symmetric(R), {}, {}};
  p.Rllt.compute(p.R);
  if (p.Rllt.info() != Eigen::Success) {
    throw ConfigError(std::string(who) + ": R must be positive definite");
  }
  if (N.size() != 0) {
    detail::require_shape(N, A.rows(), B.cols(), "N");
    detail::require_finite(N, "N");
    const Matrix RinvNt = p.Rllt.solve(N.transpose());
    p.A -= B * RinvNt;
    p.Q = symmetric(p.Q - N * RinvNt);
  }
  p.G = symmetric(B * p.Rllt.solve(B.transpose()));
  return p;
}

void require_stabilizable(const Matrix& A, const Matrix& B, bool discrete, const char* who) {
  const ComplexVector modes = uncontrollable_modes(A, B);
  for (const Complex& z : modes) {
    if (is_unstable_mode(z, discrete, A.norm())) {
      throw DesignError(std::string(who) + ": (A, B) is not stabilizable: the mode at " +
                        format_complex(z) + " is uncontrollable and not stable");
    }
  }
}

Matrix cross_or_zero(const Matrix& N, Eigen::Index n, Eigen::Index m) {
  return N.size() ? N : Matrix::Zero(n, m);
}

Matrix care_lhs(const Reduced& p, const Matrix& X) {
  return p.A.transpose() * X + X * p.A - X * p.G * X + p.Q;
}

Matrix dare_gain(const Reduced& p, const Matrix& X) {
  const Matrix S = symmetric(p.R + p.B.transpose() * X * p.B);
  return S.llt().solve(p.B.transpose() * X * p.A);
}

Matrix dare_lhs(const Reduced& p, const Matrix& X) {
  const Matrix K = dare_gain(p, X);
  return p.A.transpose() * X * p.A - X - p.A.transpose() * X * p.B * K + p.Q;
}

// Newton steps on the residual: solve the linear (Lyapunov/Stein) equation for the correction.
// Each costs O(n^3) and recovers digits the subspace or doubling method lost to conditioning.
// Newton is not monotone in the residual from a rough start, so a step that does not improve is
// still taken, and the best iterate is returned once two steps in a row have not improved it.
template <class Lhs, class Correct>
Matrix refine(const Matrix& X0, Lhs&& lhs, Correct&& correct) {
  Matrix X = X0;
  Matrix res = lhs(X);
  Matrix best = X;
  double best_norm = res.norm();
  int stalled = 0;
  for (int k = 0; k < kNewtonSteps && best_norm > 0.0; ++k) {
    Matrix Xn = symmetric(X + correct(X, res));
    if (!Xn.allFinite()) break;
    X = std::move(Xn);
    res = lhs(X);
    const double r = res.norm();
    if (r < 0.5 * best_norm) {
      best = X;
      best_norm = r;
      stalled = 0;
    } else {
      if (r < best_norm) {
        best = X;
        best_norm = r;
      }
      if (++stalled >= 2) break;
    }
  }
  return best;
}

Matrix care_solve(const Reduced& p) {
  const Eigen::Index n = p.A.rows();
  Matrix H(2 * n, 2 * n);
  H << p.A, -p.G, -p.Q, -p.A.transpose();
  const double scale = std::max(1.0, H.norm());
  const ComplexVector ev = sorted_eigenvalues(H);
  for (const Complex& z : ev) {
    if (std::abs(z.real()) <= 1e3 * kEps * scale) {
      throw DesignError("care: no stabilizing solution: the Hamiltonian has the eigenvalue " +
                        format_complex(z) + " on the imaginary axis (a mode of A on the axis is " +
                        "unobservable from Q or uncontrollable)");
    }
  }
  const detail::OrderedSchur s = detail::ordered_schur(H, [](Complex z) { return z.real() < 0; });
  if (s.nselected != n) {
    throw DesignError("care: the Hamiltonian has " + std::to_string(s.nselected) +
                      " stable eigenvalues, expected " + std::to_string(n));
  }
  const detail::CMatrix U11 = s.U.topLeftCorner(n, n);
  const detail::CMatrix U21 = s.U.bottomLeftCorner(n, n);
  // X = U21 U11^-1, computed as the solution of U11^T X^T = U21^T.
  const detail::CMatrix Xc = U11.transpose().fullPivLu().solve(U21.transpose()).transpose();
  const Matrix X0 = symmetric(Xc.real());
  return refine(
      X0, [&](const Matrix& X) { return care_lhs(p, X); },
      [&](const Matrix& X, const Matrix& res) {
        return detail::solve_lyapunov_t(p.A - p.G * X, res);
      });
}

Matrix dare_solve(const Reduced& p) {
  const Eigen::Index n = p.A.rows();
  const Matrix I = Matrix::Identity(n, n);
  // Structure-preserving doubling (Chu, Fan, Lin 2005): H_k -> X quadratically.
  Matrix Ak = p.A, Gk = p.G, Hk = p.Q;
  bool converged = false;
  for (int k = 0; k < kMaxDoublings; ++k) {
    Eigen::PartialPivLU<Matrix> W(I + Gk * Hk);
    const Matrix V1 = W.solve(Ak);
    const Matrix V2 = W.solve(Gk);
    Matrix Hn = symmetric(Hk + Ak.transpose() * Hk * V1);
    Gk = symmetric(Gk + Ak * V2 * Ak.transpose());
    Ak = Ak * V1;
    const double change = (Hn - Hk).norm();
    Hk = std::move(Hn);
    if (!Hk.allFinite()) break;
    if (change <= 1e2 * kEps * std::max(1.0, Hk.norm())) {
      converged = true;
      break;
    }
  }
  if (!converged) {
    throw DesignError("dare: the doubling iteration did not converge: the closed loop would "
                      "have a pole on the unit circle (a mode of A on it is unobservable from Q)");
  }
  return refine(
      Hk, [&](const Matrix& X) { return dare_lhs(p, X); },
      [&](const Matrix& X, const Matrix& res) {
        const Matrix Ac = p.A - p.B * dare_gain(p, X);
        return detail::solve_stein_t(Ac, res);
      });
}

void require_stable_closed_loop(const ComplexVector& L, bool discrete, const char* who) {
  for (const Complex& z : L) {
    if (discrete ? !(std::abs(z) < 1.0) : !(z.real() < 0.0)) {
      throw DesignError(std::string(who) + ": no stabilizing solution: closed-loop eigenvalue " +
                        format_complex(z) + " is not stable");
    }
  }
}

}  // namespace

RiccatiSolution care(const Matrix& A, const Matrix& B, const Matrix& Q, const Matrix& R,
                     const Matrix& N) {
  const Reduced p = reduce(A, B, Q, R, N, "care");
  require_stabilizable(A, B, false, "care");
  RiccatiSolution s;
  s.X = care_solve(p);
  const Matrix Nf = cross_or_zero(N, A.rows(), B.cols());
  s.G = p.Rllt.solve(B.transpose() * s.X + Nf.transpose());
  s.L = sorted_eigenvalues(A - B * s.G);
  require_stable_closed_loop(s.L, false, "care");
  return s;
}

RiccatiSolution dare(const Matrix& A, const Matrix& B, const Matrix& Q, const Matrix& R,
                     const Matrix& N) {
  const Reduced p = reduce(A, B, Q, R, N, "dare");
  require_stabilizable(A, B, true, "dare");
  RiccatiSolution s;
  s.X = dare_solve(p);
  const Matrix Nf = cross_or_zero(N, A.rows(), B.cols());
  const Matrix S = symmetric(B.transpose() * s.X * B + R);
  s.G = S.llt().solve(B.transpose() * s.X * A + Nf.transpose());
  s.L = sorted_eigenvalues(A - B * s.G);
  require_stable_closed_loop(s.L, true, "dare");
  return s;
}

double care_residual(const Matrix& A, const Matrix& B, const Matrix& Q, const Matrix& R,
                     const Matrix& N, const Matrix& X) {
  const Matrix Nf = cross_or_zero(N, A.rows(), B.cols());
  const Matrix XBN = X * B + Nf;
  return (A.transpose() * X + X * A - XBN * R.llt().solve(XBN.transpose()) + Q).norm();
}

double dare_residual(const Matrix& A, const Matrix& B, const Matrix& Q, const Matrix& R,
                     const Matrix& N, const Matrix& X) {
  const Matrix Nf = cross_or_zero(N, A.rows(), B.cols());
  const Matrix AXBN = A.transpose() * X * B + Nf;
  const Matrix S = B.transpose() * X * B + R;
  return (A.transpose() * X * A - X - AXBN * S.llt().solve(AXBN.transpose()) + Q).norm();
}

namespace {

Matrix checked(Matrix X, const char* who) {
  if (!X.allFinite()) {
    throw DesignError(std::string(who) + ": singular equation: two eigenvalues of A are "
                      "mirror images (lambda_i + conj(lambda_j) = 0, or lambda_i conj(lambda_j) = 1)");
  }
  return X;
}

}  // namespace

Matrix lyap(const Matrix& A, const Matrix& Q) {
  detail::require_square(A, "A");
  detail::require_shape(Q, A.rows(), A.rows(), "Q");
  return checked(detail::solve_lyapunov_t(A.transpose(), Q), "lyap");
}

Matrix dlyap(const Matrix& A, const Matrix& Q) {
  detail::require_square(A, "A");
  detail::require_shape(Q, A.rows(), A.rows(), "Q");
  return checked(detail::solve_stein_t(A.transpose(), Q), "dlyap");
}

LqrResult lqr(const Matrix& A, const Matrix& B, const Matrix& Q, const Matrix& R, const Matrix& N) {
  RiccatiSolution s = care(A, B, Q, R, N);
  return {std::move(s.G), std::move(s.X), std::move(s.L)};
}

LqrResult dlqr(const Matrix& A, const Matrix& B, const Matrix& Q, const Matrix& R,
               const Matrix& N) {
  RiccatiSolution s = dare(A, B, Q, R, N);
  return {std::move(s.G), std::move(s.X), std::move(s.L)};
}

namespace {

struct DualProblem {
  Matrix Qx;  // G QN G'
  Matrix Nx;  // G NN (or empty)
};

DualProblem dual(const Matrix& A, const Matrix& G, const Matrix& C, const Matrix& QN,
                 const Matrix& RN, const Matrix& NN) {
  detail::require_square(A, "A");
  detail::require_rows(G, A.rows(), "G", "A");
  detail::require_cols(C, A.rows(), "C", "A");
  detail::require_shape(QN, G.cols(), G.cols(), "QN");
  detail::require_shape(RN, C.rows(), C.rows(), "RN");
  DualProblem d{symmetric(G * QN * G.transpose()), {}};
  if (NN.size() != 0) {
    detail::require_shape(NN, G.cols(), C.rows(), "NN");
    d.Nx = G * NN;
  }
  return d;
}

}  // namespace

LqeResult lqe(const Matrix& A, const Matrix& G, const Matrix& C, const Matrix& QN, const Matrix& RN,
              const Matrix& NN) {
  const DualProblem d = dual(A, G, C, QN, RN, NN);
  RiccatiSolution s = care(A.transpose(), C.transpose(), d.Qx, RN, d.Nx);
  return {s.G.transpose(), std::move(s.X), std::move(s.L)};
}

LqeResult dlqe(const Matrix& A, const Matrix& G, const Matrix& C, const Matrix& QN, const Matrix& RN,
               KalmanGain gain, const Matrix& NN) {
  if (gain == KalmanGain::kFilter && NN.size() != 0) {
    throw ConfigError("dlqe: a cross covariance NN is supported with the predictor gain only");
  }
  const DualProblem d = dual(A, G, C, QN, RN, NN);
  RiccatiSolution s = dare(A.transpose(), C.transpose(), d.Qx, RN, d.Nx);
  LqeResult r{s.G.transpose(), std::move(s.X), std::move(s.L)};
  if (gain == KalmanGain::kFilter) {
    const Matrix S = symmetric(C * r.P * C.transpose() + RN);
    r.L = S.llt().solve(C * r.P).transpose();  // M = P C' (C P C' + RN)^-1
  }
  return r;
}

}  // namespace servoloop::lti
