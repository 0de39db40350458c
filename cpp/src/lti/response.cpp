#include "servoloop/lti/response.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <functional>
#include <map>
#include <unsupported/Eigen/MatrixFunctions>
#include <vector>

#include "lti/checks.hpp"
#include "servoloop/lti/analysis.hpp"

namespace servoloop::lti {

namespace {

// (Phi, Gamma) = blocks of expm([[A, B], [0, 0]] h): the exact zero-order-hold step of length h.
struct HoldStep {
  Matrix Phi, Gamma;
};

HoldStep hold_step(const Matrix& A, const Matrix& B, double h) {
  const Eigen::Index n = A.rows(), m = B.cols();
  Matrix E = Matrix::Zero(n + m, n + m);
  E.topLeftCorner(n, n) = A * h;
  E.topRightCorner(n, m) = B * h;
  const Matrix F = E.exp();
  return {F.topLeftCorner(n, n), F.topRightCorner(n, m)};
}

}  // namespace

SimulationResult lsim(const StateSpace& sys, const Matrix& U, const Vector& t, const Vector& x0_in) {
  const Eigen::Index N = t.size(), n = sys.nstates(), m = sys.ninputs();
  if (N == 0) throw ConfigError("lsim: t must hold at least one time point");
  detail::require_shape(U, N, m, "U (len(t) x inputs)");
  detail::require_finite(U, "U");
  const Vector x0 = x0_in.size() ? x0_in : Vector::Zero(n);
  detail::require_size(x0, n, "x0", "A");
  for (Eigen::Index k = 1; k < N; ++k) {
    if (!(t(k) > t(k - 1))) throw ConfigError("lsim: t must be strictly increasing (at index " +
                                              std::to_string(k) + ")");
  }
  SimulationResult r{Matrix(N, sys.noutputs()), Matrix(N, n)};
  Vector x = x0;
  HoldStep step{sys.A, sys.B};
  double h_cached = -1.0;
  for (Eigen::Index k = 0; k < N; ++k) {
    r.x.row(k) = x.transpose();
    r.y.row(k) = (sys.C * x + sys.D * U.row(k).transpose()).transpose();
    if (k + 1 == N) break;
    if (!sys.is_discrete()) {
      const double h = t(k + 1) - t(k);
      // A uniform grid reuses one exponential; rounding in t (1e-16 relative) is not a new step.
      if (std::abs(h - h_cached) > 1e-9 * h) {
        step = hold_step(sys.A, sys.B, h);
        h_cached = h;
      }
    }
    x = step.Phi * x + step.Gamma * U.row(k).transpose();
  }
  return r;
}

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// Root of g on [a, b] with g(a), g(b) of opposite sign (or zero), by Brent's method.
double brent(const std::function<double(double)>& g, double a, double b, double fa, double fb) {
  if (fa == 0.0) return a;
  if (fb == 0.0) return b;
  double c = a, fc = fa, d = b - a, e = d;
  for (int it = 0; it < 200; ++it) {
    if ((fb > 0) == (fc > 0)) {
      c = a;
      fc = fa;
      d = e = b - a;
    }
    if (std::abs(fc) < std::abs(fb)) {
      a = b;
      b = c;
      c = a;
      fa = fb;
      fb = fc;
      fc = fa;
    }
    const double tol = 2e-16 * std::abs(b) + 1e-300;
    const double xm = 0.5 * (c - b);
    if (std::abs(xm) <= tol || fb == 0.0) return b;
    if (std::abs(e) >= tol && std::abs(fa) > std::abs(fb)) {
      double p, q, r;
      const double s = fb / fa;
      if (a == c) {
        p = 2.0 * xm * s;
        q = 1.0 - s;
      } else {
        q = fa / fc;
        r = fb / fc;
        p = s * (2.0 * xm * q * (q - r) - (b - a) * (r - 1.0));
        q = (q - 1.0) * (r - 1.0) * (s - 1.0);
      }
      if (p > 0) q = -q;
      p = std::abs(p);
      if (2.0 * p < std::min(3.0 * xm * q - std::abs(tol * q), std::abs(e * q))) {
        e = d;
        d = p / q;
      } else {
        d = xm;
        e = d;
      }
    } else {
      d = xm;
      e = d;
    }
    a = b;
    fa = fb;
    b += std::abs(d) > tol ? d : (xm > 0 ? tol : -tol);
    fb = g(b);
  }
  return b;
}

// The exact unit-step response y(t) = c x(t) + d of one input/output pair, sampled on a graded
// grid (fine while fast modes are alive, coarser after) and evaluable anywhere in between.
class StepResponse {
 public:
  StepResponse(const StateSpace& sys, Eigen::Index input, Eigen::Index output)
      : A_(sys.A), b_(sys.B.col(input)), c_(sys.C.row(output)), d_(sys.D(output, input)) {
    const ComplexVector p = poles(sys);
    yinf_ = A_.rows() ? d_ - c_.dot(A_.partialPivLu().solve(b_)) : d_;
    build_grid(p);
  }

  double yinf() const { return yinf_; }
  const std::vector<double>& t() const { return t_; }
  const std::vector<double>& y() const { return y_; }
  const std::vector<double>& dy() const { return dy_; }

  /// y(t) and y'(t) at any t within the grid.
  std::pair<double, double> eval(double t) const {
    const auto it = std::upper_bound(t_.begin(), t_.end(), t);
    const std::size_t k = it == t_.begin() ? 0 : static_cast<std::size_t>(it - t_.begin() - 1);
    const double tau = t - t_[k];
    if (tau == 0.0 || A_.rows() == 0) return {y_[k], dy_[k]};
    const HoldStep s = hold_step(A_, b_, tau);
    const Vector x = s.Phi * X_.col(static_cast<Eigen::Index>(k)) + s.Gamma;
    return {c_.dot(x) + d_, c_.dot(A_ * x + b_)};
  }

 private:
  void build_grid(const ComplexVector& p) {
    const Eigen::Index n = A_.rows();
    double sigma = std::numeric_limits<double>::infinity();
    for (const Complex& z : p) sigma = std::min(sigma, -z.real());
    const double t_end = n ? (40.0 + 4.0 * static_cast<double>(n)) / sigma : 1.0;
    // Step at time t: 1/20 of the shortest time scale among the modes not yet decayed (e^-40),
    // rounded down to h0 * 2^k so that few exponentials are needed.
    double h0 = t_end / 64.0;
    for (const Complex& z : p) h0 = std::min(h0, 0.05 / std::abs(z));
    auto step_at = [&](double t) {
      double h = t_end / 64.0;
      for (const Complex& z : p) {
        if (-z.real() * t < 40.0) h = std::min(h, 0.05 / std::abs(z));
      }
      return h0 * std::exp2(std::floor(std::log2(h / h0)));
    };
    std::map<double, HoldStep> steps;
    Vector x = Vector::Zero(n);
    std::vector<Vector> xs;
    double t = 0.0;
    while (true) {
      t_.push_back(t);
      xs.push_back(x);
      y_.push_back(n ? c_.dot(x) + d_ : d_);
      dy_.push_back(n ? c_.dot(A_ * x + b_) : 0.0);
      if (t >= t_end || n == 0) break;
      if (t_.size() > 2'000'000) {
        throw DesignError("step_info: the response spans too many time scales (slowest pole " +
                          std::to_string(sigma) + " 1/s)");
      }
      const double h = step_at(t);
      auto it = steps.find(h);
      if (it == steps.end()) it = steps.emplace(h, hold_step(A_, b_, h)).first;
      x = it->second.Phi * x + it->second.Gamma;
      t += h;
    }
    X_.resize(n, static_cast<Eigen::Index>(xs.size()));
    for (std::size_t k = 0; k < xs.size(); ++k) X_.col(static_cast<Eigen::Index>(k)) = xs[k];
  }

  Matrix A_;
  Vector b_;
  Eigen::RowVectorXd c_;
  double d_;
  double yinf_ = 0.0;
  std::vector<double> t_, y_, dy_;
  Matrix X_;
};

struct Extremum {
  double t, y;
  std::size_t k;  // grid interval [t_k, t_k+1] holding it
};

// Every interior extremum: sign changes of y' between grid points, refined by root finding.
std::vector<Extremum> extrema(const StepResponse& r) {
  std::vector<Extremum> out;
  const auto& t = r.t();
  const auto& dy = r.dy();
  auto g = [&](double s) { return r.eval(s).second; };
  for (std::size_t k = 0; k + 1 < t.size(); ++k) {
    if (dy[k] == 0.0 && k > 0) {
      out.push_back({t[k], r.y()[k], k});
    } else if ((dy[k] > 0) != (dy[k + 1] > 0) && dy[k + 1] != 0.0) {
      const double te = brent(g, t[k], t[k + 1], dy[k], dy[k + 1]);
      out.push_back({te, r.eval(te).first, k});
    }
  }
  return out;
}

// First time h(t) >= 0, given h on the grid and at the extrema; NaN if never.
double first_time(const StepResponse& r, const std::vector<Extremum>& ex,
                  const std::function<double(double)>& h_of_y) {
  const auto& t = r.t();
  const auto& y = r.y();
  double best = kNaN;
  std::size_t k_best = 0;
  for (std::size_t k = 0; k < t.size(); ++k) {
    if (h_of_y(y[k]) >= 0) {
      best = t[k];
      k_best = k;
      break;
    }
  }
  for (const Extremum& e : ex) {
    if (!(e.t < best) && !std::isnan(best)) break;
    if (h_of_y(e.y) >= 0) {
      best = e.t;
      k_best = e.k;
      break;
    }
  }
  if (std::isnan(best) || best == 0.0) return best;
  // Bracket [t_j, best] with h(t_j) < 0: the last grid point before best.
  std::size_t j = k_best;
  while (j > 0 && !(t[j] < best)) --j;
  auto g = [&](double s) { return h_of_y(r.eval(s).first); };
  return brent(g, t[j], best, h_of_y(y[j]), h_of_y(r.eval(best).first));
}

}  // namespace

StepInfo step_info(const StateSpace& sys, double settling_threshold, double rise_low,
                   double rise_high, Eigen::Index input, Eigen::Index output) {
  if (sys.is_discrete()) throw ConfigError("step_info: needs a continuous-time system");
  if (input < 0 || input >= sys.ninputs() || output < 0 || output >= sys.noutputs()) {
    throw ConfigError("step_info: input/output index out of range");
  }
  for (const Complex& z : poles(sys)) {
    if (!(z.real() < 0)) {
      throw DesignError("step_info: the system is not stable (pole " + format_complex(z) +
                        "); the step response has no steady state");
    }
  }
  const StepResponse r(sys, input, output);
  StepInfo info;
  const double yinf = r.yinf();
  if (!(std::abs(yinf) > 0.0) || !std::isfinite(yinf)) return info;
  const double sgn = yinf > 0 ? 1.0 : -1.0;
  const std::vector<Extremum> ex = extrema(r);
  const auto& t = r.t();
  const auto& y = r.y();

  const double t_lo = first_time(r, ex, [&](double v) { return sgn * (v - rise_low * yinf); });
  const double t_hi = first_time(r, ex, [&](double v) { return sgn * (v - rise_high * yinf); });
  info.rise_time = t_hi - t_lo;

  // Settling: after the last time |y/yinf - 1| >= threshold (grid points and extrema).
  auto outside = [&](double v) { return std::abs(v / yinf - 1.0) - settling_threshold; };
  double t_out = kNaN;
  std::size_t k_out = 0;
  for (std::size_t k = t.size(); k-- > 0;) {
    if (outside(y[k]) >= 0) {
      t_out = t[k];
      k_out = k;
      break;
    }
  }
  for (const Extremum& e : ex) {
    if (outside(e.y) >= 0 && (std::isnan(t_out) || e.t > t_out)) {
      t_out = e.t;
      k_out = e.k;
    }
  }
  if (std::isnan(t_out)) {
    info.settling_time = 0.0;
  } else {
    std::size_t j = k_out;
    while (j < t.size() && !(t[j] > t_out)) ++j;
    auto g = [&](double s) { return outside(r.eval(s).first); };
    info.settling_time = j < t.size() ? brent(g, t_out, t[j], outside(r.eval(t_out).first),
                                              outside(y[j]))
                                      : kNaN;
  }

  // Extreme values over [0, inf): y(0), every extremum, and the limit yinf.
  double ymin_after = std::min(r.eval(t_hi).first, yinf);
  double ymax_after = std::max(r.eval(t_hi).first, yinf);
  double s_max = std::max(sgn * y[0], sgn * yinf), s_min = std::min(sgn * y[0], sgn * yinf);
  double y_at_smin = (sgn * y[0] <= sgn * yinf) ? y[0] : yinf;
  double peak = std::abs(yinf), peak_time = std::numeric_limits<double>::infinity();
  if (std::abs(y[0]) > peak) {
    peak = std::abs(y[0]);
    peak_time = 0.0;
  }
  for (const Extremum& e : ex) {
    if (e.t >= t_hi) {
      ymin_after = std::min(ymin_after, e.y);
      ymax_after = std::max(ymax_after, e.y);
    }
    s_max = std::max(s_max, sgn * e.y);
    if (sgn * e.y < s_min) {
      s_min = sgn * e.y;
      y_at_smin = e.y;
    }
    if (std::abs(e.y) > peak) {
      peak = std::abs(e.y);
      peak_time = e.t;
    }
  }
  info.settling_min = ymin_after;
  info.settling_max = ymax_after;
  const double dy_os = std::abs(s_max) - std::abs(yinf);
  info.overshoot = dy_os > 0 ? std::abs(100.0 * dy_os / yinf) : 0.0;
  info.undershoot = sgn * y_at_smin < 0 ? -100.0 * y_at_smin / yinf : 0.0;
  info.peak = peak;
  info.peak_time = peak_time;
  info.steady_state_value = yinf;
  return info;
}

}  // namespace servoloop::lti
