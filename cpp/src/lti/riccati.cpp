#include "servoloop/lti/riccati.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>

#include "lti/checks.hpp"
#include "lti/schur.hpp"
#include "servoloop/lti/analysis.hpp"

namespace servoloop::lti {

namespace {

constexpr double kEps = std::numeric_limits<double>::epsilon();
constexpr double kTiny = std::numeric_limits<double>::min();
constexpr int kNewtonSteps = 10;
constexpr int kMaxDoublings = 100;
constexpr int kMaxSmithSteps = 60;
constexpr double kMinRcond = 1e-8;  // of the Cayley transform's factors, else another shift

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

// Smith's doubling for the Stein equation D = F' D F + W (rho(F) < 1): after k steps D holds the
// first 2^k terms of sum (F')^j W F^j, three products per step. False if it does not converge.
bool smith_stein(Matrix F, const Matrix& W, Matrix& D) {
  D = W;
  for (int k = 0; k < kMaxSmithSteps; ++k) {
    const Matrix term = F.transpose() * D * F;
    D += term;
    if (!D.allFinite()) return false;
    if (term.norm() <= kEps * D.norm()) return true;
    F = F * F;
  }
  return false;
}

// D with Ac' D Ac - D + W = 0: Smith's doubling, or Bartels-Stewart when Ac is too close to the
// unit circle for the doubling to converge.
Matrix stein_correction(const Matrix& Ac, const Matrix& W) {
  Matrix D;
  if (smith_stein(Ac, W, D)) return D;
  return detail::solve_stein_t(Ac, W);
}

// D with Ac' D + D Ac + W = 0 (Ac stable): the Cayley transform F = (Ac + pI)(Ac - pI)^-1 turns it
// into the Stein equation D = F' D F + 2p (Ac' - pI)^-1 W (Ac - pI)^-1; then as stein_correction.
Matrix lyapunov_correction(const Matrix& Ac, const Matrix& W) {
  const Eigen::Index n = Ac.rows();
  const double p = std::max(Ac.norm() / std::sqrt(static_cast<double>(n)), kTiny);
  Matrix shifted = Ac;
  shifted.diagonal().array() -= p;
  const Eigen::PartialPivLU<Matrix> lu(shifted);  // Ac - pI: invertible for stable Ac
  Matrix plus = Ac;
  plus.diagonal().array() += p;
  const Matrix F = lu.solve(plus);  // (Ac - pI)^-1 (Ac + pI) = (Ac + pI)(Ac - pI)^-1: they commute
  const Matrix right = lu.solve(Matrix::Identity(n, n));    // (Ac - pI)^-1
  const Matrix Wc = symmetric(2.0 * p * right.transpose() * W * right);
  Matrix D;
  if (smith_stein(F, Wc, D)) return D;
  return detail::solve_lyapunov_t(Ac, W);
}

// Newton steps on the residual: solve the linear (Lyapunov/Stein) equation for the correction.
// Each costs O(n^3) and recovers digits the doubling (or subspace) method lost to conditioning.
// No step is taken once the residual is at `floor` (the rounding level of the terms it cancels,
// where a step cannot improve it). Newton is not monotone in the residual from a rough start, so
// a step that does not improve is still taken, and the best iterate is returned once two steps in
// a row have not improved it.
struct Refined {
  Matrix X;
  double residual;  ///< Frobenius norm of the equation's left-hand side at X
  double terms;     ///< norm of the terms that residual cancels (its rounding level over eps)
};

template <class Lhs, class Correct>
Refined refine(const Matrix& X0, double terms, double floor, Lhs&& lhs, Correct&& correct) {
  Matrix X = X0;
  Matrix res = lhs(X);
  Matrix best = X;
  double best_norm = res.norm();
  int stalled = 0;
  for (int k = 0; k < kNewtonSteps && best_norm > floor; ++k) {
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
  return {std::move(best), best_norm, terms};
}

// How the Newton corrections are solved: kFast by doubling (Smith, after a Cayley transform for
// the CARE), kExact by Bartels-Stewart on the complex Schur form (several times slower).
enum class Correction { kFast, kExact };

// Size of the terms the CARE / DARE residual at X cancels: eps times it is its rounding level.
double care_terms(const Reduced& p, const Matrix& X) {
  return p.Q.norm() + 2.0 * (p.A.transpose() * X).norm() + (X * p.G * X).norm();
}

double dare_terms(const Reduced& p, const Matrix& X) {
  const Matrix AtX = p.A.transpose() * X;
  return p.Q.norm() + X.norm() + 2.0 * (AtX * p.A).norm() + (AtX * p.B * dare_gain(p, X)).norm();
}

// Residual level at which the refinement stops, in eps times the terms. A fast CARE correction (a
// Cayley transform and a Smith doubling) costs about a third of the whole design at n = 12, so the
// CARE stops at 64: on tools/bench/bench_lti.py's n = 12 problem that is 90 us and a long-double
// residual of 1.9e-11 (SciPy 9.0e-11), where going on to 1 costs 172 us for 3.5e-12. The DARE's
// corrections are cheaper and go to 1, the exact ones (Schur path) too.
constexpr double kCareFastFloorUlps = 64.0;

Refined care_refine(const Reduced& p, const Matrix& X0, Correction how) {
  const double terms = care_terms(p, X0);
  const double floor = (how == Correction::kFast ? kCareFastFloorUlps : 1.0) * kEps * terms;
  return refine(X0, terms, floor, [&](const Matrix& X) { return care_lhs(p, X); },
                [&](const Matrix& X, const Matrix& res) {
                  const Matrix Ac = p.A - p.G * X;
                  return how == Correction::kFast ? lyapunov_correction(Ac, res) : detail::solve_lyapunov_t(Ac, res);
                });
}

Refined dare_refine(const Reduced& p, const Matrix& X0, Correction how) {
  const double terms = dare_terms(p, X0);
  return refine(X0, terms, kEps * terms, [&](const Matrix& X) { return dare_lhs(p, X); },
                [&](const Matrix& X, const Matrix& res) {
                  const Matrix Ac = p.A - p.B * dare_gain(p, X);
                  return how == Correction::kFast ? stein_correction(Ac, res) : detail::solve_stein_t(Ac, res);
                });
}

// Structure-preserving doubling (Chu, Fan, Lin 2005) on X = H + A' X (I + G X)^-1 A with G, H >= 0:
// A+ = A (I + GH)^-1 A, G+ = G + A (I + GH)^-1 G A', H+ = H + A' H (I + GH)^-1 A; H -> X
// quadratically. Empty when it does not converge (a closed-loop pole on the unit circle).
//
// It stops when a step changes H by rounding only, or one step earlier once the convergence is
// seen to be quadratic: the error left after a step is about the square of that step's change
// (relative to |H|), so a change below kQuadraticStop that is also far below the previous change
// (c_k <= c_{k-1}^1.5, which the linear convergence near a unit-circle pole never gives) leaves
// an error under eps for the refinement to check. The two halves of (I + GH)^-1 [A G] come
// from one factorization and one solve, and the products reuse a workspace; the sums and
// symmetrizations are the ones the residual sweep (tools/bench/riccati_sweep.py) was taken with,
// whose 80 residuals this version reproduces (to three digits).
constexpr double kQuadraticStop = 1e-9;

std::optional<Matrix> doubling(Matrix Ak, Matrix Gk, Matrix Hk) {
  const Eigen::Index n = Ak.rows();
  Matrix W(n, n), rhs(n, 2 * n), V(n, 2 * n), T(n, n), S(n, n);
  Eigen::PartialPivLU<Matrix> lu(n);
  double previous = std::numeric_limits<double>::infinity();
  for (int k = 0; k < kMaxDoublings; ++k) {
    W.noalias() = Gk * Hk;
    W.diagonal().array() += 1.0;
    lu.compute(W);
    rhs << Ak, Gk;
    V.noalias() = lu.solve(rhs);  // [V1 V2] = (I + GH)^-1 [A G]
    T.noalias() = Ak.transpose() * Hk;
    S.noalias() = T * V.leftCols(n);  // A' H V1: symmetric up to rounding
    S += Hk;
    T = 0.5 * (S + S.transpose());  // H+
    const double change = (T - Hk).norm();
    Hk.swap(T);
    T.noalias() = Ak * V.rightCols(n);
    S.noalias() = T * Ak.transpose();  // A V2 A'
    S += Gk;
    Gk = 0.5 * (S + S.transpose());
    T.noalias() = Ak * V.leftCols(n);
    Ak.swap(T);
    if (!Hk.allFinite()) return std::nullopt;
    const double size = std::max(1.0, Hk.norm());
    if (change <= 1e2 * kEps * size) return Hk;
    const double relative = change / size;
    if (relative <= kQuadraticStop && relative <= std::pow(previous, 1.5)) return Hk;
    previous = relative;
  }
  return std::nullopt;
}

// The CARE as a doubling problem (Chu, Fan, Lin, Wang 2004): the Cayley transform
// (H - gI)^-1 (H + gI) of the Hamiltonian maps its stable eigenvalues lambda to
// (lambda + g) / (lambda - g) inside the unit circle and has the same stable subspace [I; X].
// Written in the doubling's form it gives, with Ag = A - gI and V = Ag + G Ag^-T Q,
// A0 = I + 2g V^-1, G0 = 2g V^-1 G Ag^-T, H0 = 2g V^-T Q Ag^-1. g above the size of A keeps Ag
// well conditioned (V = Ag (I + Ag^-1 G Ag^-T Q) is then invertible too).
std::optional<Matrix> care_doubling(const Reduced& p, double g) {
  Matrix Ag = p.A;
  Ag.diagonal().array() -= g;
  const Eigen::PartialPivLU<Matrix> ag(Ag);
  if (!(ag.rcond() > kMinRcond)) return std::nullopt;
  const Matrix AgInv = ag.inverse();
  const Eigen::PartialPivLU<Matrix> v(Matrix(Ag + p.G * AgInv.transpose() * p.Q));
  if (!(v.rcond() > kMinRcond)) return std::nullopt;
  const Matrix VInv = v.inverse();
  Matrix A0 = 2.0 * g * VInv;
  A0.diagonal().array() += 1.0;
  const Matrix G0 = symmetric(2.0 * g * VInv * p.G * AgInv.transpose());
  const Matrix H0 = symmetric(2.0 * g * VInv.transpose() * p.Q * AgInv);
  if (!A0.allFinite() || !G0.allFinite() || !H0.allFinite()) return std::nullopt;
  return doubling(std::move(A0), G0, H0);
}

// The shift g sets the doubling's speed: a stable eigenvalue lambda of the closed loop maps to
// (lambda + g) / (lambda - g), so g near the closed loop's typical |lambda| converges in fewest
// steps. That size is estimated from A (|A|_F / sqrt(n), the RMS singular value) or, when A is
// small, from the gain the weights ask for (sqrt(|G|_F |Q|_F) / sqrt(n), the scalar case's
// closed loop). Should A - gI or V be nearly singular there (g close to an eigenvalue of A),
// g = |A|_F (at least the spectral radius) is tried before giving up.
std::optional<Matrix> care_doubling(const Reduced& p) {
  const double rms = 1.0 / std::sqrt(static_cast<double>(std::max<Eigen::Index>(p.A.rows(), 1)));
  const double size = std::max({p.A.norm(), std::sqrt(p.G.norm() * p.Q.norm()), kTiny});
  if (std::optional<Matrix> X = care_doubling(p, rms * size)) return X;
  return care_doubling(p, 1.5 * size);
}

// The stable invariant subspace of the Hamiltonian from its ordered complex Schur form: slower
// than the doubling, and the path that names why there is no solution.
Refined care_schur(const Reduced& p) {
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
  return care_refine(p, symmetric(Xc.real()), Correction::kExact);
}

// Relative residual (over the terms it cancels) up to which the fast path's answer is kept. Above
// it, on problems so ill conditioned that the fast corrections could not reach the rounding level,
// the slower exact path runs as well and the smaller residual wins: the fast path never returns a
// worse residual than the exact one would have.
constexpr double kAcceptRelative = 1e-12;

template <class Exact>
Matrix better_of(Refined fast, Exact&& exact) {
  if (fast.residual <= kAcceptRelative * fast.terms) return std::move(fast.X);
  Refined slow = exact();
  return slow.residual < fast.residual ? std::move(slow.X) : std::move(fast.X);
}

Matrix care_solve(const Reduced& p) {
  std::optional<Matrix> X0 = care_doubling(p);
  if (!X0) return care_schur(p).X;
  return better_of(care_refine(p, *X0, Correction::kFast), [&] { return care_schur(p); });
}

Matrix dare_solve(const Reduced& p) {
  std::optional<Matrix> X0 = doubling(p.A, p.G, p.Q);
  if (!X0) {
    throw DesignError("dare: the doubling iteration did not converge: the closed loop would "
                      "have a pole on the unit circle (a mode of A on it is unobservable from Q)");
  }
  return better_of(dare_refine(p, *X0, Correction::kFast), [&] { return dare_refine(p, *X0, Correction::kExact); });
}

bool stable(const Complex& z, bool discrete) { return discrete ? std::abs(z) < 1.0 : z.real() < 0.0; }

bool stable(const ComplexVector& L, bool discrete) {
  return std::all_of(L.begin(), L.end(), [&](const Complex& z) { return stable(z, discrete); });
}

void require_stable_closed_loop(const ComplexVector& L, bool discrete, const char* who) {
  for (const Complex& z : L) {
    if (!stable(z, discrete)) {
      throw DesignError(std::string(who) + ": no stabilizing solution: closed-loop eigenvalue " +
                        format_complex(z) + " is not stable");
    }
  }
}

// A stabilizing solution proves (A, B) stabilizable, so the staircase that names an
// unstabilizable mode runs only when it can matter: when the solve fails, or when a closed-loop
// pole lies within the guard band of the stability boundary (an uncontrollable mode stays a pole
// of A - BG whatever G). Either way its error, when it has one, comes first, as it always did.
template <class Solve>
Matrix solve_explained(const Matrix& A, const Matrix& B, bool discrete, const char* who, Solve&& solve) {
  try {
    return solve();
  } catch (const DesignError&) {
    require_stabilizable(A, B, discrete, who);
    throw;
  }
}

void check_closed_loop(const Matrix& A, const Matrix& B, const ComplexVector& L, bool discrete,
                       const char* who) {
  const double scale = A.norm();
  for (const Complex& z : L) {
    if (is_unstable_mode(z, discrete, scale)) {
      require_stabilizable(A, B, discrete, who);
      break;
    }
  }
  require_stable_closed_loop(L, discrete, who);
}

}  // namespace

RiccatiSolution care(const Matrix& A, const Matrix& B, const Matrix& Q, const Matrix& R,
                     const Matrix& N) {
  const Reduced p = reduce(A, B, Q, R, N, "care");
  const Matrix Nf = cross_or_zero(N, A.rows(), B.cols());
  RiccatiSolution s;
  const auto finish = [&](Matrix X) {
    s.X = std::move(X);
    s.G = p.Rllt.solve(B.transpose() * s.X + Nf.transpose());
    s.L = sorted_eigenvalues(A - B * s.G);
  };
  finish(solve_explained(A, B, false, "care", [&] { return care_solve(p); }));
  if (!stable(s.L, false)) {
    // The doubling's answer does not stabilize: the Schur path says why (an eigenvalue of the
    // Hamiltonian on the axis), or finds the stabilizing solution the doubling missed.
    finish(solve_explained(A, B, false, "care", [&] { return care_schur(p).X; }));
  }
  check_closed_loop(A, B, s.L, false, "care");
  return s;
}

RiccatiSolution dare(const Matrix& A, const Matrix& B, const Matrix& Q, const Matrix& R,
                     const Matrix& N) {
  const Reduced p = reduce(A, B, Q, R, N, "dare");
  RiccatiSolution s;
  s.X = solve_explained(A, B, true, "dare", [&] { return dare_solve(p); });
  const Matrix Nf = cross_or_zero(N, A.rows(), B.cols());
  const Matrix S = symmetric(B.transpose() * s.X * B + R);
  s.G = S.llt().solve(B.transpose() * s.X * A + Nf.transpose());
  s.L = sorted_eigenvalues(A - B * s.G);
  check_closed_loop(A, B, s.L, true, "dare");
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
