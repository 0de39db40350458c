#pragma once
// Clamped cubic spline through waypoints (t_i, p_i): C2, cubic on each interval, with the
// velocities at the first and last waypoint chosen. Slopes m_i solve the tridiagonal system
// h_i m_{i-1} + 2 (h_{i-1} + h_i) m_i + h_{i-1} m_{i+1} = 3 (h_i d_{i-1} + h_{i-1} d_i),
// h_i = t_{i+1} - t_i, d_i = (p_{i+1} - p_i)/h_i, m_0 = v_start, m_n = v_end (the same spline as
// scipy.interpolate.CubicSpline with bc_type=((1, v_start), (1, v_end))).
#include <array>
#include <span>
#include <vector>

#include "servoloop/control/trajectory.hpp"

namespace servoloop::control {

/// Cubic spline through waypoints; construction allocates, sample() does not.
class CubicSplineTrajectory final : public Trajectory {
 public:
  /// times_s strictly increasing (>= 2 points, all finite), positions [u] of the same size,
  /// boundary velocities [u/s] finite. Throws ConfigError otherwise. Time is measured from
  /// times_s[0]: sample(t) is the spline at times_s[0] + t.
  CubicSplineTrajectory(std::span<const double> times_s, std::span<const double> positions,
                        double start_velocity = 0.0, double end_velocity = 0.0);

  double duration() const noexcept override { return knots_.back() - knots_.front(); }
  TrajectorySample sample(double t_s) const noexcept override;

  /// Waypoint times as given [s].
  const std::vector<double>& knots() const noexcept { return knots_; }
  /// Velocity at each waypoint [u/s] (the spline's slopes m_i).
  const std::vector<double>& knot_velocities() const noexcept { return slopes_; }

 private:
  std::vector<double> knots_, slopes_;
  std::vector<std::array<double, 4>> coeffs_;  // per interval: p = c0 + c1 s + c2 s^2 + c3 s^3
};

}  // namespace servoloop::control
