#pragma once
// Algebraic Riccati and Lyapunov equations, and the LQR / LQE designs built on them.
//  - care: structure-preserving doubling on the Cayley transform of the Hamiltonian, then
//    Newton-Kleinman refinement; the stable invariant subspace from an ordered complex Schur form
//    when the doubling fails (docs/lti/riccati.md).
//  - dare: structure-preserving doubling (needs no inverse of A), then Newton-Hewer refinement.
// Names and return values follow python-control (care/dare -> X, L, G; lqr -> K, S, E).
#include "servoloop/lti/types.hpp"

namespace servoloop::lti {

/// Solution of a Riccati equation: X, closed-loop eigenvalues L = eig(A - B G), gain G.
struct RiccatiSolution {
  Matrix X;
  ComplexVector L;
  Matrix G;
};

/// Stabilizing X of A'X + XA - (XB + N) R^-1 (B'X + N') + Q = 0; G = R^-1 (B'X + N').
/// N may be empty (zero). DesignError names an unstabilizable mode or an eigenvalue of the
/// Hamiltonian on the imaginary axis.
RiccatiSolution care(const Matrix& A, const Matrix& B, const Matrix& Q, const Matrix& R,
                     const Matrix& N = {});

/// Stabilizing X of A'XA - X - (A'XB + N)(B'XB + R)^-1 (B'XA + N') + Q = 0;
/// G = (B'XB + R)^-1 (B'XA + N'). DesignError as for care (unit circle instead of axis).
RiccatiSolution dare(const Matrix& A, const Matrix& B, const Matrix& Q, const Matrix& R,
                     const Matrix& N = {});

/// Frobenius norm of the left-hand side of the CARE at X (the residual).
double care_residual(const Matrix& A, const Matrix& B, const Matrix& Q, const Matrix& R,
                     const Matrix& N, const Matrix& X);
/// Frobenius norm of the left-hand side of the DARE at X (the residual).
double dare_residual(const Matrix& A, const Matrix& B, const Matrix& Q, const Matrix& R,
                     const Matrix& N, const Matrix& X);

/// X with A X + X A' + Q = 0 (python-control's lyap); DesignError if A has eigenvalues
/// lambda_i + conj(lambda_j) = 0.
Matrix lyap(const Matrix& A, const Matrix& Q);
/// X with A X A' - X + Q = 0 (python-control's dlyap).
Matrix dlyap(const Matrix& A, const Matrix& Q);

/// LQR gain of u = -K x: K, S (the CARE solution), E = eig(A - B K) (python-control's lqr).
struct LqrResult {
  Matrix K;
  Matrix S;
  ComplexVector E;
};

/// Continuous LQR minimizing the integral of x'Qx + u'Ru + 2x'Nu.
LqrResult lqr(const Matrix& A, const Matrix& B, const Matrix& Q, const Matrix& R,
              const Matrix& N = {});
/// Discrete LQR minimizing the sum of x'Qx + u'Ru + 2x'Nu.
LqrResult dlqr(const Matrix& A, const Matrix& B, const Matrix& Q, const Matrix& R,
               const Matrix& N = {});

/// Estimator gain L, error covariance P, estimator poles E = eig(A - L C).
struct LqeResult {
  Matrix L;
  Matrix P;
  ComplexVector E;
};

/// Which discrete Kalman gain dlqe returns.
enum class KalmanGain {
  kPredictor,  ///< L: x[k+1|k] = A x[k|k-1] + B u + L (y - C x[k|k-1])  (python-control)
  kFilter,     ///< M: x[k|k] = x[k|k-1] + M (y - C x[k|k-1]), L = A M     (MATLAB's dlqe)
};

/// Continuous Kalman-Bucy gain for x' = A x + B u + G w, y = C x + v, E[ww'] = QN, E[vv'] = RN,
/// E[wv'] = NN (may be empty).
LqeResult lqe(const Matrix& A, const Matrix& G, const Matrix& C, const Matrix& QN,
              const Matrix& RN, const Matrix& NN = {});
/// Discrete steady-state Kalman gain; P is the a-priori (predicted) covariance in both cases.
/// NN (cross covariance) is accepted with the predictor gain only.
LqeResult dlqe(const Matrix& A, const Matrix& G, const Matrix& C, const Matrix& QN,
               const Matrix& RN, KalmanGain gain = KalmanGain::kPredictor, const Matrix& NN = {});

}  // namespace servoloop::lti
