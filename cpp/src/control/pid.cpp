// Pid: the per-axis step in Astrom & Wittenmark's order (P, D, v, u = sat(v), then I for the
// next sample) and, for compat simple_pid, in simple-pid's order (I first, clamped to the
// output limits). Scalar code per axis keeps the listing readable and branches per-axis options
// without temporaries; nothing here allocates after the constructor.
#include "servoloop/control/pid.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <utility>

namespace servoloop::control {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

// Nearest representative of an angle difference in [-pi, pi]; remainder() is exact.
double wrap_pi(double x) noexcept { return std::remainder(x, 2.0 * std::numbers::pi); }

// Continuous dead zone: zero inside [-width, width], shifted by the width outside, so the
// P term does not jump at the edge. width = 0 returns e unchanged (bit for bit).
double dead_zone(double e, double width) noexcept { return e - std::clamp(e, -width, width); }

double clamp(double x, double lo, double hi) noexcept { return std::min(std::max(x, lo), hi); }

bool all_finite(const double* x, Eigen::Index n) noexcept {
  for (Eigen::Index i = 0; i < n; ++i) {
    if (!std::isfinite(x[i])) return false;
  }
  return true;
}

}  // namespace

Pid::Pid(PidParams params) : params_(std::move(params)) {
  params_.validate();
  const Eigen::Index n = size();
  needs_velocity_ = std::find(params_.derivative.begin(), params_.derivative.end(),
                              DerivativeMode::kMeasured) != params_.derivative.end();
  const bool averages = std::find(params_.derivative.begin(), params_.derivative.end(),
                                  DerivativeMode::kMovingAverage) != params_.derivative.end();
  for (Vector* v : {&tf_s_, &tt_s_, &ad_, &bf_, &bi_, &a0_, &i_, &d_state_, &r_old_, &y_old_, &u_,
                    &p_, &d_, &ff_last_, &ep_last_, &d_base_, &u_manual_}) {
    v->setZero(n);
  }
  window_.setZero(n, averages ? params_.derivative_window : 0);
  resolve_coefficients();
  clear_state();
}

void Pid::resolve_coefficients() noexcept {
  const double h = params_.dt_s;
  for (Eigen::Index i = 0; i < size(); ++i) {
    const double kp = params_.kp[i], ki = params_.ki[i], kd = params_.kd[i];
    const double n = params_.n_filter[i];
    tf_s_[i] = n > 0.0 ? (kd == 0.0 ? 0.0 : std::abs(kd / kp) / n) : params_.tf_s[i];
    bf_[i] = 1.0 / (tf_s_[i] + h);
    ad_[i] = tf_s_[i] / (tf_s_[i] + h);
    bi_[i] = ki * h;
    double tt = params_.tt_s[i];
    if (tt == 0.0) {
      // sqrt(Ti Td) = sqrt(kd/ki); Ti = kp/ki without D; a pure I controller tracks in one step.
      if (ki == 0.0) {
        tt = kInf;
      } else if (kd != 0.0) {
        tt = std::sqrt(std::abs(kd / ki));
      } else if (kp != 0.0) {
        tt = std::abs(kp / ki);
      } else {
        tt = h;
      }
      tt = std::max(tt, h);
    }
    tt_s_[i] = tt;
    a0_[i] = h / tt;
  }
}

double Pid::clamp_integral(Eigen::Index i, double value) const noexcept {
  return clamp(value, params_.integral_min[i], params_.integral_max[i]);
}

void Pid::clear_state() noexcept {
  const bool simple_pid = params_.compat == PidCompat::kSimplePid;
  for (Eigen::Index i = 0; i < size(); ++i) {
    // simple-pid's reset() clamps its zero integral into the output limits.
    const double i0 = simple_pid ? clamp(0.0, params_.output_min[i], params_.output_max[i]) : 0.0;
    i_[i] = clamp_integral(i, i0);
  }
  for (Vector* v : {&d_state_, &r_old_, &y_old_, &u_, &p_, &d_, &ff_last_, &ep_last_, &d_base_}) {
    v->setZero();
  }
  window_.setZero();
  window_pos_ = 0;
  window_count_ = 0;
  first_ = true;
}

void Pid::reset() noexcept {
  clear_state();
  fault_ = false;
}

double Pid::update(double r, double y, double feedforward) noexcept {
  return step(Eigen::Map<const Vector>(&r, 1), Eigen::Map<const Vector>(&y, 1), &feedforward,
              nullptr, 1, 0)[0];
}

double Pid::update(double r, double y, double feedforward, double velocity) noexcept {
  return step(Eigen::Map<const Vector>(&r, 1), Eigen::Map<const Vector>(&y, 1), &feedforward,
              &velocity, 1, 1)[0];
}

const Pid::Vector& Pid::update(const VectorRef& r, const VectorRef& y) noexcept {
  return step(r, y, nullptr, nullptr, 0, 0);
}

const Pid::Vector& Pid::update(const VectorRef& r, const VectorRef& y,
                               const VectorRef& feedforward) noexcept {
  return step(r, y, feedforward.data(), nullptr, feedforward.size(), 0);
}

const Pid::Vector& Pid::update(const VectorRef& r, const VectorRef& y, const VectorRef& feedforward,
                               const VectorRef& velocity) noexcept {
  return step(r, y, feedforward.data(), velocity.data(), feedforward.size(), velocity.size());
}

bool Pid::inputs_valid(const VectorRef& r, const VectorRef& y, const double* ff,
                       const double* velocity, Eigen::Index ff_size,
                       Eigen::Index v_size) const noexcept {
  const Eigen::Index n = size();
  if (r.size() != n || y.size() != n || (ff != nullptr && ff_size != n)) return false;
  if (needs_velocity_ && (velocity == nullptr || v_size != n)) return false;
  return all_finite(r.data(), n) && all_finite(y.data(), n) &&
         (ff == nullptr || all_finite(ff, n)) && (!needs_velocity_ || all_finite(velocity, n));
}

const Pid::Vector& Pid::step(const VectorRef& r, const VectorRef& y, const double* ff,
                             const double* velocity, Eigen::Index ff_size,
                             Eigen::Index v_size) noexcept {
  if (!inputs_valid(r, y, ff, velocity, ff_size, v_size)) {
    fault_ = true;  // hold the last command; the state is untouched
    return u_;
  }
  if (first_) {  // no previous sample: the difference is zero, so there is no derivative kick
    r_old_ = r;
    y_old_ = y;
  }
  const bool simple_pid = params_.compat == PidCompat::kSimplePid;
  for (Eigen::Index i = 0; i < size(); ++i) {
    const double ffi = ff != nullptr ? ff[i] : 0.0;
    if (simple_pid) {
      step_axis_simple_pid(i, r[i], y[i], ffi);
    } else {
      step_axis(i, r[i], y[i], ffi, needs_velocity_ ? velocity[i] : 0.0);
    }
  }
  if (window_.cols() > 0 && !first_) {
    window_pos_ = (window_pos_ + 1) % window_.cols();
    window_count_ = std::min(window_count_ + 1, window_.cols());
  }
  first_ = false;
  return u_;
}

double Pid::error(Eigen::Index i, double r, double y) const noexcept {
  const double e = params_.wrap[i] ? wrap_pi(r - y) : r - y;
  return dead_zone(e, params_.deadband[i]);
}

double Pid::derivative_delta(Eigen::Index i, double r, double y) const noexcept {
  const double c = params_.c[i];
  if (params_.wrap[i] && params_.compat == PidCompat::kNone) {
    return c * wrap_pi(r - r_old_[i]) - wrap_pi(y - y_old_[i]);
  }
  // (c r - y) - (c r_old - y_old): for c = 1 this is simple-pid's error - last_error exactly.
  return (c * r - y) - (c * r_old_[i] - y_old_[i]);
}

double Pid::derivative_term(Eigen::Index i, double r, double y, double velocity) noexcept {
  const double h = params_.dt_s;
  switch (params_.derivative[i]) {
    case DerivativeMode::kFiltered:
      // The listing's D = ad D + bd delta, bd = kd/(Tf + h), kept as kd times the filtered
      // derivative (bf = 1/(Tf + h)) so that set_gains() can move kd without a step.
      d_state_[i] = ad_[i] * d_state_[i] + derivative_delta(i, r, y) * bf_[i];
      d_base_[i] = d_state_[i];
      return params_.kd[i] * d_base_[i];
    case DerivativeMode::kMovingAverage: {
      if (first_) {
        d_base_[i] = 0.0;
      } else {
        window_(i, window_pos_) = derivative_delta(i, r, y) / h;
        const Eigen::Index count = std::min(window_count_ + 1, window_.cols());
        d_base_[i] = window_.row(i).head(count).sum() / static_cast<double>(count);
      }
      return params_.kd[i] * d_base_[i];
    }
    case DerivativeMode::kMeasured: {
      const double dr = params_.wrap[i] ? wrap_pi(r - r_old_[i]) : r - r_old_[i];
      d_base_[i] = params_.c[i] * dr / h - velocity;
      return params_.kd[i] * d_base_[i];
    }
  }
  return 0.0;
}

double Pid::constrain(Eigen::Index i, double v) const noexcept {
  const double rate = params_.output_rate_limit[i];
  if (rate < kInf) {
    const double step = rate * params_.dt_s;
    v = clamp(v, u_[i] - step, u_[i] + step);
  }
  return clamp(v, params_.output_min[i], params_.output_max[i]);  // last: limits always hold
}

void Pid::integrate(Eigen::Index i, double e, double u, double v) noexcept {
  const double inc = bi_[i] * e;
  switch (params_.anti_windup[i]) {
    case AntiWindup::kNone:
      i_[i] = i_[i] + inc;
      break;
    case AntiWindup::kClamp:
      // Conditional integration: hold I only while the increment pushes further into the limit.
      if (!((u < v && inc > 0.0) || (u > v && inc < 0.0))) i_[i] = i_[i] + inc;
      break;
    case AntiWindup::kBackCalculation:
      i_[i] = i_[i] + inc + a0_[i] * (u - v);
      break;
  }
  i_[i] = clamp_integral(i, i_[i]);
}

void Pid::step_axis(Eigen::Index i, double r, double y, double ff, double velocity) noexcept {
  const double e = error(i, r, y);
  // b r - y, with y seen as r - e when the error was wrapped or dead-zoned.
  const bool mapped = params_.wrap[i] || params_.deadband[i] > 0.0;
  const double ep = params_.b[i] * r - (mapped ? r - e : y);
  const double p = params_.kp[i] * ep;
  const double d = derivative_term(i, r, y, velocity);
  if (manual_) {
    // The integrator tracks the manual output so that set_auto() resumes without a step.
    const double u = constrain(i, u_manual_[i]);
    i_[i] = clamp_integral(i, u - p - d - ff);
    u_[i] = u;
  } else {
    const double v = p + i_[i] + d + ff;
    const double u = constrain(i, v);
    integrate(i, e, u, v);
    u_[i] = u;
  }
  p_[i] = p;
  d_[i] = d;
  ff_last_[i] = ff;
  ep_last_[i] = ep;
  r_old_[i] = r;
  y_old_[i] = y;
}

void Pid::step_axis_simple_pid(Eigen::Index i, double r, double y, double ff) noexcept {
  if (manual_) return;  // simple-pid in manual mode returns its last output untouched
  const double h = params_.dt_s;
  const double lo = params_.output_min[i], hi = params_.output_max[i];
  // simple-pid: d_input/d_error from the raw values, error_map (wrap, dead zone) on error only.
  const double delta = derivative_delta(i, r, y);
  const double e = error(i, r, y);
  const double p = params_.kp[i] * e;
  i_[i] = clamp_integral(i, clamp(i_[i] + params_.ki[i] * e * h, lo, hi));
  const double d = params_.kd[i] * delta / h;
  u_[i] = clamp(p + i_[i] + d + ff, lo, hi);
  p_[i] = p;
  d_[i] = d;
  r_old_[i] = r;
  y_old_[i] = y;
}

bool Pid::set_manual(const VectorRef& u) noexcept {
  if (u.size() != size() || !all_finite(u.data(), size())) return false;
  u_manual_ = u;
  manual_ = true;
  for (Eigen::Index i = 0; i < size(); ++i) {
    u_[i] = clamp(u[i], params_.output_min[i], params_.output_max[i]);
    if (params_.compat == PidCompat::kNone) {
      i_[i] = clamp_integral(i, u_[i] - p_[i] - d_[i] - ff_last_[i]);
    }
  }
  return true;
}

bool Pid::set_manual(double u) noexcept { return set_manual(Eigen::Map<const Vector>(&u, 1)); }

void Pid::set_auto() noexcept {
  if (!manual_) return;
  manual_ = false;
  if (params_.compat != PidCompat::kSimplePid) return;  // I already tracks the manual output
  // simple-pid's set_auto_mode(True, last_output): reset, then I = clamp(last_output).
  clear_state();
  for (Eigen::Index i = 0; i < size(); ++i) {
    i_[i] = clamp_integral(i, clamp(u_manual_[i], params_.output_min[i], params_.output_max[i]));
  }
}

bool Pid::set_gains(const VectorRef& kp, const VectorRef& ki, const VectorRef& kd) noexcept {
  const Eigen::Index n = size();
  if (kp.size() != n || ki.size() != n || kd.size() != n) return false;
  if (!all_finite(kp.data(), n) || !all_finite(ki.data(), n) || !all_finite(kd.data(), n)) {
    return false;
  }
  for (Eigen::Index i = 0; i < n; ++i) {
    if (params_.n_filter[i] > 0.0 && kp[i] == 0.0 && kd[i] != 0.0) return false;
  }
  if (params_.compat == PidCompat::kNone) {
    for (Eigen::Index i = 0; i < n; ++i) {
      // New gains on the last sample's signals; the integrator takes the difference.
      const double p_new = kp[i] * ep_last_[i];
      const double d_new = kd[i] * d_base_[i];
      i_[i] = clamp_integral(i, i_[i] + (p_[i] - p_new) + (d_[i] - d_new));
      p_[i] = p_new;
      d_[i] = d_new;
    }
  }
  params_.kp = kp;
  params_.ki = ki;
  params_.kd = kd;
  resolve_coefficients();
  return true;
}

}  // namespace servoloop::control
