#pragma once
// Pole placement by state feedback u = -K x: Ackermann's formula (single input) and robust
// eigenstructure assignment (multi-input, Kautsky-Nichols-Van Dooren method 0).
#include "servoloop/lti/types.hpp"

namespace servoloop::lti {

/// Coefficients [1, c1, ..., cn] of prod (s - p_i); complex poles must come in conjugate pairs
/// (ConfigError otherwise), so the coefficients are real.
Vector poly(const ComplexVector& roots);

/// Gain K (1 x n) with eig(A - B K) = poles for a single-input controllable (A, B), by
/// Ackermann's formula; any multiplicity is accepted. DesignError names an uncontrollable mode.
Matrix acker(const Matrix& A, const Matrix& B, const ComplexVector& poles);

/// Gain K (m x n) with eig(A - B K) = poles, choosing well-conditioned closed-loop eigenvectors
/// (KNV method 0, conjugate pairs kept together). A pole may repeat up to rank(B) times.
/// DesignError for an uncontrollable mode, rank-deficient B, or too many repetitions.
Matrix place(const Matrix& A, const Matrix& B, const ComplexVector& poles, int max_iterations = 50);

}  // namespace servoloop::lti
