// Clamped cubic spline: slopes from the tridiagonal system (Thomas algorithm; the matrix is
// strictly diagonally dominant, so no pivoting is needed), then Hermite cubics per interval.
#include <algorithm>
#include <string>

#include "servoloop/control/cubic_spline_trajectory.hpp"
#include "checks.hpp"

namespace servoloop::control {
namespace {

constexpr const char* kWho = "CubicSplineTrajectory";

void validate(std::span<const double> t, std::span<const double> p, double v0, double vn) {
  if (t.size() < 2 || t.size() != p.size()) {
    throw ConfigError(std::string(kWho) + ": needs at least 2 waypoints and as many positions "
                      "as times (got " + std::to_string(t.size()) + " times, " +
                      std::to_string(p.size()) + " positions)");
  }
  for (std::size_t i = 0; i < t.size(); ++i) {
    detail::require_finite(kWho, "times_s[" + std::to_string(i) + "]", t[i]);
    detail::require_finite(kWho, "positions[" + std::to_string(i) + "]", p[i]);
    if (i > 0 && !(t[i] > t[i - 1])) {
      detail::fail(kWho, "times_s[" + std::to_string(i) + "]", t[i],
                   "times must be strictly increasing");
    }
  }
  detail::require_finite(kWho, "start_velocity", v0);
  detail::require_finite(kWho, "end_velocity", vn);
}

}  // namespace

CubicSplineTrajectory::CubicSplineTrajectory(std::span<const double> times_s,
                                             std::span<const double> positions,
                                             double start_velocity, double end_velocity) {
  validate(times_s, positions, start_velocity, end_velocity);
  const std::size_t n = times_s.size() - 1;  // intervals
  knots_.assign(times_s.begin(), times_s.end());
  std::vector<double> h(n), slope(n);
  for (std::size_t i = 0; i < n; ++i) {
    h[i] = times_s[i + 1] - times_s[i];
    slope[i] = (positions[i + 1] - positions[i]) / h[i];
  }
  slopes_.assign(n + 1, 0.0);
  slopes_[0] = start_velocity;
  slopes_[n] = end_velocity;
  if (n > 1) {
    // Unknowns m_1..m_n-1: forward elimination, then back substitution.
    std::vector<double> diag(n), rhs(n);
    for (std::size_t i = 1; i < n; ++i) {
      diag[i] = 2.0 * (h[i - 1] + h[i]);
      rhs[i] = 3.0 * (h[i] * slope[i - 1] + h[i - 1] * slope[i]);
    }
    rhs[1] -= h[1] * slopes_[0];
    rhs[n - 1] -= h[n - 2] * slopes_[n];
    for (std::size_t i = 2; i < n; ++i) {
      const double w = h[i] / diag[i - 1];  // lower(i) = h_i, upper(i-1) = h_i-2
      diag[i] -= w * h[i - 2];
      rhs[i] -= w * rhs[i - 1];
    }
    slopes_[n - 1] = rhs[n - 1] / diag[n - 1];
    for (std::size_t i = n - 1; i-- > 1;) {
      slopes_[i] = (rhs[i] - h[i - 1] * slopes_[i + 1]) / diag[i];
    }
  }
  coeffs_.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    const double m0 = slopes_[i], m1 = slopes_[i + 1], d = slope[i];
    coeffs_[i] = {positions[i], m0, (3.0 * d - 2.0 * m0 - m1) / h[i],
                  (m0 + m1 - 2.0 * d) / (h[i] * h[i])};
  }
}

TrajectorySample CubicSplineTrajectory::sample(double t_s) const noexcept {
  const double t = knots_.front() + std::clamp(t_s, 0.0, duration());
  const auto it = std::upper_bound(knots_.begin(), knots_.end(), t);
  const std::ptrdiff_t after = it - knots_.begin();  // first knot past t
  const std::size_t i =
      std::min(static_cast<std::size_t>(std::max<std::ptrdiff_t>(after - 1, 0)), coeffs_.size() - 1);
  const auto& c = coeffs_[i];
  const double s = t - knots_[i];
  return {c[0] + s * (c[1] + s * (c[2] + s * c[3])), c[1] + s * (2.0 * c[2] + s * 3.0 * c[3]),
          2.0 * c[2] + s * 6.0 * c[3], 6.0 * c[3]};
}

}  // namespace servoloop::control
