// Saturation and rate limiter.
#include "servoloop/control/limiters.hpp"

#include <algorithm>
#include <cmath>

#include "checks.hpp"

namespace servoloop::control {

Saturation::Saturation(double lower, double upper)
    : lower_(lower), upper_(upper), y_(std::clamp(0.0, lower, upper)) {
  if (std::isnan(lower) || std::isnan(upper) || lower > upper) {
    detail::fail("Saturation", "lower", lower,
                 "needs lower <= upper, neither NaN (upper = " + std::to_string(upper) + ")");
  }
}

double Saturation::update(double x) noexcept {
  if (!std::isfinite(x)) {
    ++rejected_;
    return y_;
  }
  y_ = std::clamp(x, lower_, upper_);
  saturated_ = y_ != x;
  return y_;
}

RateLimiter::RateLimiter(double rise_rate, double fall_rate, double dt_s, double initial)
    : rise_(rise_rate), fall_(fall_rate), dt_s_(dt_s), y_(initial) {
  detail::require_positive("RateLimiter", "rise_rate", rise_rate, true);
  detail::require_positive("RateLimiter", "fall_rate", fall_rate, true);
  detail::require_positive("RateLimiter", "dt_s", dt_s);
  detail::require_finite("RateLimiter", "initial", initial);
}

double RateLimiter::update(double x) noexcept {
  if (!std::isfinite(x)) {
    ++rejected_;
    return y_;
  }
  const double step = std::clamp(x - y_, -fall_ * dt_s_, rise_ * dt_s_);
  limited_ = step != x - y_;
  // Land on x exactly when the step is not limited (y + (x - y) may round off x).
  y_ = limited_ ? y_ + step : x;
  return y_;
}

void RateLimiter::reset(double y) noexcept {
  if (!std::isfinite(y)) return;
  y_ = y;
  limited_ = false;
}

}  // namespace servoloop::control
