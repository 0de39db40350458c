// Moving average over a fixed window (equations in moving_average.hpp).
#include "servoloop/control/moving_average.hpp"

#include <algorithm>
#include <cmath>
#include <string>

#include "checks.hpp"

namespace servoloop::control {

MovingAverage::MovingAverage(std::size_t window) {
  if (window < 1 || window > kMaxWindow) {
    detail::fail("MovingAverage", "window", static_cast<double>(window),
                 "must be in 1.." + std::to_string(kMaxWindow));
  }
  buffer_.assign(window, 0.0);
}

void MovingAverage::add(double x) noexcept {
  const double t = sum_ + x;
  compensation_ += std::abs(sum_) >= std::abs(x) ? (sum_ - t) + x : (x - t) + sum_;
  sum_ = t;
}

double MovingAverage::update(double x) noexcept {
  if (!std::isfinite(x)) {
    ++rejected_;
    return y_;
  }
  add(x);
  add(-buffer_[pos_]);
  buffer_[pos_] = x;
  pos_ = pos_ + 1 == buffer_.size() ? 0 : pos_ + 1;
  y_ = (sum_ + compensation_) / static_cast<double>(buffer_.size());
  return y_;
}

void MovingAverage::reset(double x) noexcept {
  if (!std::isfinite(x)) return;
  std::fill(buffer_.begin(), buffer_.end(), x);
  pos_ = 0;
  sum_ = x * static_cast<double>(buffer_.size());
  compensation_ = 0.0;
  y_ = x;
}

}  // namespace servoloop::control
