#include "servoloop/lti/discretize.hpp"

#include <Eigen/Dense>
#include <cmath>
#include <unsupported/Eigen/MatrixFunctions>

#include "lti/checks.hpp"

namespace servoloop::lti {

C2dMethod parse_c2d_method(std::string_view name) {
  if (name == "zoh") return C2dMethod::kZoh;
  if (name == "foh") return C2dMethod::kFoh;
  if (name == "tustin" || name == "bilinear") return C2dMethod::kTustin;
  if (name == "euler") return C2dMethod::kEuler;
  if (name == "backward_diff") return C2dMethod::kBackwardDiff;
  throw ConfigError("c2d: unknown method '" + std::string(name) +
                    "'; use zoh, foh, tustin (bilinear), euler or backward_diff");
}

Matrix expm(const Matrix& M) {
  detail::require_square(M, "matrix");
  detail::require_finite(M, "matrix");
  return M.exp();
}

namespace {

StateSpace zoh(const StateSpace& s, double dt) {
  const Eigen::Index n = s.nstates(), m = s.ninputs();
  Matrix E = Matrix::Zero(n + m, n + m);
  E.topLeftCorner(n, n) = s.A * dt;
  E.topRightCorner(n, m) = s.B * dt;
  const Matrix F = E.exp();
  return StateSpace(F.topLeftCorner(n, n), F.topRightCorner(n, m), s.C, s.D, dt);
}

StateSpace foh(const StateSpace& s, double dt) {
  // scipy's construction: expm([[A dt, B dt, 0], [0, 0, I], [0, 0, 0]]).
  const Eigen::Index n = s.nstates(), m = s.ninputs();
  Matrix E = Matrix::Zero(n + 2 * m, n + 2 * m);
  E.topLeftCorner(n, n) = s.A * dt;
  E.block(0, n, n, m) = s.B * dt;
  E.block(n, n + m, m, m).setIdentity();
  const Matrix F = E.exp();
  const Matrix M11 = F.topLeftCorner(n, n);
  const Matrix M12 = F.block(0, n, n, m);
  const Matrix M13 = F.block(0, n + m, n, m);
  return StateSpace(M11, M12 - M13 + M11 * M13, s.C, s.D + s.C * M13, dt);
}

// Generalized bilinear transform (alpha = 0 Euler, 1/2 Tustin, 1 backward difference) with the
// transform step h (dt, or the prewarped step for Tustin) and the sample time dt.
StateSpace gbt(const StateSpace& s, double h, double alpha, double dt) {
  const Eigen::Index n = s.nstates();
  const Matrix I = Matrix::Identity(n, n);
  const Eigen::PartialPivLU<Matrix> ima((I - alpha * h * s.A).eval());
  const Eigen::PartialPivLU<Matrix> imat((I - alpha * h * s.A).transpose().eval());
  if (std::abs(ima.determinant()) < 1e-300) {
    throw DesignError("c2d: I - alpha dt A is singular for this sample time");
  }
  const Matrix Ad = ima.solve(I + (1.0 - alpha) * h * s.A);
  const Matrix Bd = ima.solve(h * s.B);
  // C (I - alpha h A)^-1, as scipy: solve the transposed system.
  const Matrix Cd = imat.solve(s.C.transpose()).transpose();
  const Matrix Dd = s.D + alpha * s.C * Bd;
  return StateSpace(Ad, Bd, Cd, Dd, dt);
}

}  // namespace

StateSpace c2d(const StateSpace& sys, double dt, C2dMethod method,
               std::optional<double> prewarp_rad_s) {
  if (sys.is_discrete()) throw ConfigError("c2d: the system is already discrete");
  if (!(dt > 0.0 && std::isfinite(dt))) {
    throw ConfigError("c2d: dt must be a positive sample time [s], got " + std::to_string(dt));
  }
  if (prewarp_rad_s && method != C2dMethod::kTustin) {
    throw ConfigError("c2d: prewarp_frequency applies to the tustin method only");
  }
  switch (method) {
    case C2dMethod::kZoh:
      return zoh(sys, dt);
    case C2dMethod::kFoh:
      return foh(sys, dt);
    case C2dMethod::kTustin: {
      double h = dt;
      if (prewarp_rad_s) {
        const double w = *prewarp_rad_s;
        if (!(w > 0.0) || w * dt / 2.0 >= M_PI / 2.0) {
          throw ConfigError("c2d: prewarp_frequency must be in (0, pi/dt) [rad/s]");
        }
        h = 2.0 * std::tan(w * dt / 2.0) / w;  // as python-control: Tustin with this step
      }
      return gbt(sys, h, 0.5, dt);
    }
    case C2dMethod::kEuler:
      return gbt(sys, dt, 0.0, dt);
    case C2dMethod::kBackwardDiff:
      return gbt(sys, dt, 1.0, dt);
  }
  throw ConfigError("c2d: unknown method");
}

DiscreteNoise van_loan(const Matrix& A, const Matrix& Qc, double dt) {
  detail::require_square(A, "A");
  detail::require_shape(Qc, A.rows(), A.rows(), "Qc");
  if (!(dt > 0.0)) throw ConfigError("van_loan: dt must be positive [s]");
  const Eigen::Index n = A.rows();
  Matrix M = Matrix::Zero(2 * n, 2 * n);
  M.topLeftCorner(n, n) = -A * dt;
  M.topRightCorner(n, n) = Qc * dt;
  M.bottomRightCorner(n, n) = A.transpose() * dt;
  const Matrix F = M.exp();
  DiscreteNoise r;
  r.Ad = F.bottomRightCorner(n, n).transpose();
  const Matrix Qd = r.Ad * F.topRightCorner(n, n);
  r.Qd = 0.5 * (Qd + Qd.transpose());
  return r;
}

}  // namespace servoloop::lti
