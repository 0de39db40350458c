#pragma once
// Controllability and observability: Kalman matrices for display, and decisions made by an
// orthogonal staircase reduction (as SLICOT AB01OD / MATLAB ctrbf), which stays right where the
// rank of [B AB ... A^(n-1)B] does not (its columns grow like |lambda|^(n-1)).
#include "servoloop/lti/types.hpp"

namespace servoloop::lti {

/// Kalman controllability matrix [B, AB, ..., A^(n-1) B] (n x n*m).
Matrix ctrb(const Matrix& A, const Matrix& B);

/// Kalman observability matrix [C; CA; ...; C A^(n-1)] (n*p x n).
Matrix obsv(const Matrix& A, const Matrix& C);

/// Orthogonal controllability staircase: Q^T A Q = [Ac *; 0 Au], Q^T B = [Bc; 0].
struct Staircase {
  Matrix A;         ///< Q^T A Q, controllable part first
  Matrix B;         ///< Q^T B
  Matrix Q;         ///< orthogonal transformation (columns: controllable subspace first)
  Eigen::Index ncontrollable = 0;  ///< dimension of the controllable subspace
};

/// Default rank tolerance of the staircase: n * eps * max(||A||_1, ||B||_1, 1).
double default_rank_tolerance(const Matrix& A, const Matrix& B);

/// Staircase reduction of (A, B); tol < 0 selects default_rank_tolerance.
Staircase controllability_staircase(const Matrix& A, const Matrix& B, double tol = -1.0);

/// Eigenvalues of A that B cannot move (sorted), with algebraic multiplicity.
ComplexVector uncontrollable_modes(const Matrix& A, const Matrix& B, double tol = -1.0);
/// Eigenvalues of A that C cannot see (sorted), with algebraic multiplicity.
ComplexVector unobservable_modes(const Matrix& A, const Matrix& C, double tol = -1.0);

/// (A, B) completely controllable.
bool is_controllable(const Matrix& A, const Matrix& B, double tol = -1.0);
/// (A, C) completely observable.
bool is_observable(const Matrix& A, const Matrix& C, double tol = -1.0);
/// Every uncontrollable mode is stable (Re < 0, or |z| < 1 when discrete).
bool is_stabilizable(const Matrix& A, const Matrix& B, bool discrete = false, double tol = -1.0);
/// Every unobservable mode is stable (Re < 0, or |z| < 1 when discrete).
bool is_detectable(const Matrix& A, const Matrix& C, bool discrete = false, double tol = -1.0);

/// PBH margin at lambda: smallest singular value of [A - lambda I, B] divided by
/// max(||A||_1, ||B||_1, 1); zero exactly when lambda is an uncontrollable eigenvalue.
double pbh_margin(const Matrix& A, const Matrix& B, Complex lambda);

/// True when a mode is unstable for the given time domain, with a small guard band so that a
/// computed 1e-17 on the imaginary axis (or unit circle) counts as not stable.
bool is_unstable_mode(Complex lambda, bool discrete, double scale = 1.0);

/// Eigenvalues of a real square matrix, sorted by real part then imaginary part.
ComplexVector sorted_eigenvalues(const Matrix& M);

}  // namespace servoloop::lti
