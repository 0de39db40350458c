#pragma once
// Step 3 of DESIGN.md ("estimate"): an optional per-joint estimator between the drive's
// feedback and the joint's controller. The loop stays independent of any estimator library:
// it sees this interface; FilterEstimator adapts any filter with the alpha-beta filter's calls.
#include <utility>

namespace servoloop::rt {

/// Position/velocity estimate of one joint from its measured position. Every call is noexcept
/// and allocation-free (the loop calls them each cycle).
class JointEstimator {
 public:
  virtual ~JointEstimator() = default;
  /// Restart at rest at the measured position [rad] (arm, fault reset).
  virtual void reset(double position_rad) noexcept = 0;
  /// One new measured position [rad], one sample period after the previous one.
  virtual void update(double position_rad) noexcept = 0;
  virtual double position_rad() const noexcept = 0;    ///< estimated position [rad]
  virtual double velocity_rad_s() const noexcept = 0;  ///< estimated velocity [rad/s]
};

/// A JointEstimator over a filter with step(z), reset(x, v), position() and velocity()
/// (e.g. lti::AlphaBetaFilter).
template <class Filter>
class FilterEstimator final : public JointEstimator {
 public:
  explicit FilterEstimator(Filter filter) : filter_(std::move(filter)) {}
  void reset(double position_rad) noexcept override { filter_.reset(position_rad, 0.0); }
  void update(double position_rad) noexcept override { filter_.step(position_rad); }
  double position_rad() const noexcept override { return filter_.position(); }
  double velocity_rad_s() const noexcept override { return filter_.velocity(); }
  const Filter& filter() const noexcept { return filter_; }

 private:
  Filter filter_;
};

}  // namespace servoloop::rt
