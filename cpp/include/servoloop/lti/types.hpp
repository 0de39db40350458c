#pragma once
// Shared vocabulary of the lti area: dynamic-size Eigen types for design code, and its errors.
#include <Eigen/Core>
#include <complex>
#include <string>

#include "servoloop/core/error.hpp"

namespace servoloop::lti {

using Matrix = Eigen::MatrixXd;
using Vector = Eigen::VectorXd;
using ComplexVector = Eigen::VectorXcd;
using Complex = std::complex<double>;

/// A design or analysis request that has no answer for this system (unstabilizable pair,
/// pole that cannot be placed, Riccati equation without a stabilizing solution); the message
/// names the offending eigenvalue or dimension.
class DesignError : public Error {
 public:
  using Error::Error;
};

/// Formats a complex number the way messages print eigenvalues ("-1.5+2j", "0.3").
std::string format_complex(Complex z);

}  // namespace servoloop::lti
