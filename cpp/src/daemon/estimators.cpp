#include "estimators.hpp"

#include <cmath>


namespace servoloop::daemon {

namespace {

lti::Matrix constant_velocity(double dt) {
  lti::Matrix a(2, 2);
  a << 1.0, dt, 0.0, 1.0;
  return a;
}

// Process noise of white acceleration held over a sample, E[w w'] = s^2 G G' with G = [dt^2/2, dt].
lti::Matrix acceleration_noise(double dt, double accel_std) {
  lti::Vector g(2);
  g << 0.5 * dt * dt, dt;
  return accel_std * accel_std * g * g.transpose();
}

lti::Matrix prior(double measurement_variance, double velocity_std) {
  lti::Matrix p = lti::Matrix::Zero(2, 2);
  p(0, 0) = measurement_variance;
  p(1, 1) = velocity_std * velocity_std;
  return p;
}

}  // namespace

KalmanJointEstimator::KalmanJointEstimator(double dt_s, double accel_std, double measurement_variance,
                                           double velocity_std)
    : filter_(constant_velocity(dt_s), lti::Matrix::Zero(2, 1), lti::Matrix{{1.0, 0.0}},
              acceleration_noise(dt_s, accel_std), lti::Matrix::Constant(1, 1, measurement_variance),
              lti::Vector::Zero(2), prior(measurement_variance, velocity_std)),
      u_(lti::Vector::Zero(1)),
      y_(lti::Vector::Zero(1)),
      x0_(lti::Vector::Zero(2)) {}

void KalmanJointEstimator::reset(double position_rad) noexcept {
  x0_(0) = position_rad;
  x0_(1) = 0.0;
  filter_.reset(x0_);
}

void KalmanJointEstimator::update(double position_rad) noexcept {
  filter_.predict(u_);
  y_(0) = position_rad;
  filter_.update(y_);  // a NaN sample is rejected (counted) and the prediction kept
}

std::unique_ptr<rt::JointEstimator> make_estimator(const JointConfig& joint, const drivers::Drive& drive,
                                                   double rate_hz) {
  if (!joint.observer) return nullptr;
  const ObserverConfig& o = *joint.observer;
  const double dt = 1.0 / rate_hz;
  const double q = o.resolution > 0.0 ? o.resolution : drive.position_resolution_rad();
  if (o.type == ObserverType::kKalman) {
    return std::make_unique<KalmanJointEstimator>(dt, o.accel_std, q * q / 12.0, joint.velocity_limit_rad_s);
  }
  lti::AlphaBetaParams p = o.alpha > 0.0 ? lti::AlphaBetaParams{dt, o.alpha, o.beta, 0.0}
                                         : lti::alpha_beta_gains(dt, o.accel_std, q);
  return std::make_unique<rt::FilterEstimator<lti::AlphaBetaFilter>>(lti::AlphaBetaFilter(p));
}

}  // namespace servoloop::daemon
