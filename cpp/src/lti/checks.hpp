#pragma once
// Argument checks shared by the lti sources: every message names the argument and what fits.
#include <Eigen/SVD>
#include <string>

#include "servoloop/lti/types.hpp"

namespace servoloop::lti::detail {

inline std::string shape(const Matrix& M) {
  return std::to_string(M.rows()) + "x" + std::to_string(M.cols());
}

inline void require_square(const Matrix& M, const char* name) {
  if (M.rows() != M.cols()) {
    throw ConfigError(std::string(name) + " must be square, got " + shape(M));
  }
}

inline void require_rows(const Matrix& M, Eigen::Index rows, const char* name, const char* ref) {
  if (M.rows() != rows) {
    throw ConfigError(std::string(name) + " must have " + std::to_string(rows) + " rows (as " + ref +
                      "), got " + shape(M));
  }
}

inline void require_cols(const Matrix& M, Eigen::Index cols, const char* name, const char* ref) {
  if (M.cols() != cols) {
    throw ConfigError(std::string(name) + " must have " + std::to_string(cols) + " columns (as " +
                      ref + "), got " + shape(M));
  }
}

inline void require_shape(const Matrix& M, Eigen::Index rows, Eigen::Index cols, const char* name) {
  if (M.rows() != rows || M.cols() != cols) {
    throw ConfigError(std::string(name) + " must be " + std::to_string(rows) + "x" +
                      std::to_string(cols) + ", got " + shape(M));
  }
}

inline void require_size(const Vector& v, Eigen::Index n, const char* name, const char* ref) {
  if (v.size() != n) {
    throw ConfigError(std::string(name) + " must have " + std::to_string(n) + " entries (as " + ref +
                      "), got " + std::to_string(v.size()));
  }
}

inline void require_finite(const Matrix& M, const char* name) {
  if (!M.allFinite()) throw ConfigError(std::string(name) + " contains NaN or Inf");
}

/// Symmetric (to a relative 1e-10) check for weights and covariances.
inline void require_symmetric(const Matrix& M, const char* name) {
  require_square(M, name);
  require_finite(M, name);
  if ((M - M.transpose()).norm() > 1e-10 * std::max(1.0, M.norm())) {
    throw ConfigError(std::string(name) + " must be symmetric");
  }
}

/// Rank tolerance for an SVD of M: max(rows, cols) * eps * sigma_max (NumPy's matrix_rank rule).
template <class Svd>
double svd_tolerance(const Svd& svd, const Matrix& M) {
  const double smax = svd.singularValues().size() ? svd.singularValues()(0) : 0.0;
  return static_cast<double>(std::max(M.rows(), M.cols())) * Eigen::NumTraits<double>::epsilon() *
         std::max(smax, 1e-300);
}

}  // namespace servoloop::lti::detail
