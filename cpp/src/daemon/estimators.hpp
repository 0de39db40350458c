#pragma once
// [joints.<name>.observer] -> an rt::JointEstimator the loop runs in front of the controller.
#include <memory>

#include "servoloop/daemon/config.hpp"
#include "servoloop/drivers/drive.hpp"
#include "servoloop/lti/observers.hpp"
#include "servoloop/rt/joint_estimator.hpp"

namespace servoloop::daemon {

/// Kalman filter on the constant-velocity model x = [position, velocity], white acceleration
/// noise (discretized exactly), position measured with variance r. Its gain starts from the prior
/// (position known to the measurement, velocity to velocity_std) and converges to the steady-state
/// (alpha-beta) gain. Allocation-free per update.
class KalmanJointEstimator final : public rt::JointEstimator {
 public:
  KalmanJointEstimator(double dt_s, double accel_std, double measurement_variance, double velocity_std);
  void reset(double position_rad) noexcept override;
  void update(double position_rad) noexcept override;
  double position_rad() const noexcept override { return filter_.x()(0); }
  double velocity_rad_s() const noexcept override { return filter_.x()(1); }
  const lti::KalmanFilter& filter() const noexcept { return filter_; }

 private:
  lti::KalmanFilter filter_;
  lti::Vector u_;  // the model has no input: a zero of size 1
  lti::Vector y_;  // the measurement, preallocated
  lti::Vector x0_;
};

/// The estimator a joint's observer table asks for, at rate_hz; nullptr without one. Its
/// measurement noise is the observer's resolution, or else the drive's position step.
std::unique_ptr<rt::JointEstimator> make_estimator(const JointConfig& joint, const drivers::Drive& drive,
                                                   double rate_hz);

}  // namespace servoloop::daemon
