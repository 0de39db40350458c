// JerkProfile and the time-optimal planner. From a state (v0, a0) within the limits, every
// time-optimal motion to rest is one of three families (checked against ruckig in
// tests/python/test_trajectory_ruckig.py), ordered by the distance they cover:
//  A: change the velocity to a minimum vp <= min(vn, 0), then to 0 (vp from -vmax up);
//  G: only when a0 brakes the current motion too weakly (a0 > 0 > vn or a0 < 0 < vn): ramp a0
//     to a_m between 0 and a0, then change the velocity to 0 (a_m sweeps 0..a0);
//  B: change the velocity to a maximum vp >= max(vn, 0), then to 0 (vp up to +vmax);
// where vn = v0 + a0|a0|/(2 jmax) is the velocity reached by ramping a0 to 0 at once. The
// covered distance rises monotonically and continuously along A, G, B, so one parameter u
// over their concatenation is found by a bracketing root search; beyond the ends, a cruise at
// +-vmax is added.
#include <algorithm>
#include <cmath>
#include <limits>

#include "servoloop/control/jerk_profile.hpp"

namespace servoloop::control {

MotionState advance(const MotionState& s, double jerk, double t_s) noexcept {
  const double t = t_s;
  return {s.position + t * (s.velocity + t * (s.acceleration / 2.0 + t * jerk / 6.0)),
          s.velocity + t * (s.acceleration + t * jerk / 2.0), s.acceleration + t * jerk};
}

JerkProfile::JerkProfile(MotionState start) noexcept : start_(start), end_(start) {}

bool JerkProfile::append(double duration_s, double jerk) noexcept {
  if (size_ == kMaxSegments) return false;
  const double d = std::max(duration_s, 0.0);
  segments_[size_] = Segment{duration(), d, jerk, end_};
  ++size_;
  end_ = advance(end_, jerk, d);
  return true;
}

namespace {

// Only the end state of a profile: what the root search needs, without storing segments. Its
// arithmetic is JerkProfile's, so a search result and the profile built from it agree exactly.
struct EndState {
  MotionState end_;
  MotionState end() const noexcept { return end_; }
  void append(double duration_s, double jerk) noexcept {
    end_ = advance(end_, jerk, std::max(duration_s, 0.0));
  }
};

// Appends to `out` (a JerkProfile or an EndState) the 3 segments taking its end (v, a) to
// (target_velocity, 0) in minimum time.
template <typename Sink>
void velocity_change(Sink& out, double target_velocity, double amax, double jerk) noexcept {
  const double v0 = out.end().velocity, a0 = out.end().acceleration;
  // Velocity reached by bringing a to 0 at once; the target is above it: accelerate (s = +1).
  const double v_natural = v0 + a0 * std::abs(a0) / (2.0 * jerk);
  const double s = target_velocity >= v_natural ? 1.0 : -1.0;
  const double a0s = s * a0, dv = s * (target_velocity - v0);
  double peak = std::sqrt(std::max(jerk * dv + a0s * a0s / 2.0, 0.0));
  double hold = 0.0;
  if (peak > amax) {
    peak = amax;
    hold = (dv - (2.0 * amax * amax - a0s * a0s) / (2.0 * jerk)) / amax;
  }
  out.append((peak - a0s) / jerk, s * jerk);
  out.append(hold, 0.0);
  out.append(peak / jerk, -s * jerk);
}

}  // namespace

bool JerkProfile::append_velocity_change(double target_velocity, double max_acceleration,
                                         double max_jerk) noexcept {
  if (size_ + 3 > kMaxSegments) return false;
  velocity_change(*this, target_velocity, max_acceleration, max_jerk);
  return true;
}

double JerkProfile::duration() const noexcept {
  if (size_ == 0) return 0.0;
  const Segment& last = segments_[size_ - 1];
  return last.start_s + last.duration_s;
}

TrajectorySample JerkProfile::sample(double t_s) const noexcept {
  if (size_ == 0 || !(t_s < duration())) {
    return {end_.position, end_.velocity, end_.acceleration, 0.0};  // at rest after the end
  }
  std::size_t i = 0;
  while (i + 1 < size_ && segments_[i + 1].start_s <= t_s) ++i;
  const Segment& seg = segments_[i];
  const MotionState s = advance(seg.start, seg.jerk, std::max(t_s - seg.start_s, 0.0));
  return {s.position, s.velocity, s.acceleration, seg.jerk};
}

MotionState project_into_limits(const MotionState& s, const MotionLimits& limits) noexcept {
  const double vmax = limits.max_velocity, amax = limits.max_acceleration;
  const double jmax = limits.max_jerk;
  MotionState out{s.position, std::clamp(s.velocity, -vmax, vmax),
                  std::clamp(s.acceleration, -amax, amax)};
  // Keep v and shrink |a| until ramping a to 0 at once stays within +-vmax.
  const double room = out.acceleration > 0.0 ? vmax - out.velocity : out.velocity + vmax;
  const double a_max_here = std::sqrt(std::max(2.0 * jmax * room, 0.0));
  if (std::abs(out.acceleration) > a_max_here) {
    out.acceleration = std::copysign(a_max_here, out.acceleration);
  }
  return out;
}

namespace {

// The families A, G, B of the file comment over one parameter u in [0, length()]. Where a
// family meets vn with the first velocity change reversing a0 (the weak-brake case), the
// distance grows like sqrt(|vp - vn|); there the parameter is w = sqrt(|vp - vn|), which
// keeps the distance Lipschitz in u and the bisection accurate to round-off.
class ProfileFamily {
 public:
  ProfileFamily(const MotionState& start, const MotionLimits& limits) noexcept
      : start_(start), vmax_(limits.max_velocity), amax_(limits.max_acceleration),
        jmax_(limits.max_jerk) {
    const double a0 = start.acceleration;
    vn_ = start.velocity + a0 * std::abs(a0) / (2.0 * jmax_);
    weak_brake_ = (a0 > 0.0 && vn_ < 0.0) || (a0 < 0.0 && vn_ > 0.0);
    sqrt_a_ = weak_brake_ && vn_ < 0.0;  // A ends at vn
    sqrt_b_ = weak_brake_ && vn_ > 0.0;  // B starts at vn
    const double low = std::min(vn_, 0.0), high = std::max(vn_, 0.0);
    length_a_ = sqrt_a_ ? std::sqrt(std::max(vn_ + vmax_, 0.0)) : std::max(low + vmax_, 0.0);
    length_g_ = weak_brake_ ? std::abs(a0) : 0.0;
    length_b_ = sqrt_b_ ? std::sqrt(std::max(vmax_ - vn_, 0.0)) : std::max(vmax_ - high, 0.0);
  }

  double length() const noexcept { return length_a_ + length_g_ + length_b_; }

  // The member at u, as a stored profile.
  JerkProfile at(double u) const noexcept {
    JerkProfile p(start_);
    emit(u, p);
    return p;
  }
  // The distance the member at u covers.
  double distance_at(double u) const noexcept {
    EndState e{start_};
    emit(u, e);
    return e.end().position - start_.position;
  }

  // Velocity change to vp, a cruise at vp for cruise_s, velocity change to rest.
  template <typename Sink>
  void through_velocity(double vp, double cruise_s, Sink& out) const noexcept {
    velocity_change(out, vp, amax_, jmax_);
    out.append(cruise_s, 0.0);
    velocity_change(out, 0.0, amax_, jmax_);
  }
  JerkProfile through_velocity(double vp, double cruise_s) const noexcept {
    JerkProfile p(start_);
    through_velocity(vp, cruise_s, p);
    return p;
  }

  double vmax() const noexcept { return vmax_; }

 private:
  template <typename Sink>
  void emit(double u, Sink& out) const noexcept {
    if (u <= length_a_) {
      const double w = length_a_ - u;
      through_velocity(sqrt_a_ ? vn_ - w * w : -vmax_ + u, 0.0, out);
      return;
    }
    u -= length_a_;
    if (u <= length_g_) {
      const double a0 = start_.acceleration;
      const double a_m = a0 > 0.0 ? u : a0 + u;
      out.append(std::abs(a_m - a0) / jmax_, std::copysign(jmax_, a_m - a0));
      velocity_change(out, 0.0, amax_, jmax_);
      return;
    }
    u = std::min(u - length_g_, length_b_);
    const double vp = sqrt_b_ ? vn_ + u * u : std::max(vn_, 0.0) + u;
    through_velocity(std::clamp(vp, -vmax_, vmax_), 0.0, out);
  }

  MotionState start_;
  double vmax_, amax_, jmax_;
  double vn_ = 0.0;
  bool weak_brake_ = false, sqrt_a_ = false, sqrt_b_ = false;
  double length_a_ = 0.0, length_g_ = 0.0, length_b_ = 0.0;
};

double distance(const JerkProfile& p) noexcept { return p.end().position - p.start().position; }

// The member of the family that covers distance d, d_low < d < d_high:
// regula falsi with the Illinois modification (superlinear on this monotone, Lipschitz
// function), with a bisection step whenever three steps failed to halve the bracket, so it is
// never much slower than bisection. Stops at round-off level: |error| <= 8 eps scale.
// d_low, d_high: the distances at u = 0 and u = L (computed by the caller).
JerkProfile solve_monotone(const ProfileFamily& family, double d, double d_low,
                           double d_high) noexcept {
  double lo = 0.0, hi = family.length();
  double f_lo = d_low - d, f_hi = d_high - d;
  const double tol =
      8.0 * std::numeric_limits<double>::epsilon() * std::max(std::abs(d_low), std::abs(d_high));
  int side = 0;  // which end moved last: -1 lo, +1 hi
  double width = hi - lo;
  for (int k = 0; k < 200; ++k) {
    const bool bisect = k % 3 == 2 && hi - lo > 0.5 * width;
    if (k % 3 == 2) width = hi - lo;
    double u = bisect ? 0.5 * (lo + hi) : lo - f_lo * (hi - lo) / (f_hi - f_lo);
    if (!(u > lo && u < hi)) u = 0.5 * (lo + hi);
    if (!(u > lo && u < hi)) break;  // the bracket is one ulp wide
    const double f = family.distance_at(u) - d;
    if (std::abs(f) <= tol) return family.at(u);
    if (f < 0.0) {
      lo = u;
      f_lo = f;
      if (side == -1) f_hi /= 2.0;
      side = -1;
    } else {
      hi = u;
      f_hi = f;
      if (side == +1) f_lo /= 2.0;
      side = +1;
    }
  }
  return -f_lo <= f_hi ? family.at(lo) : family.at(hi);
}

}  // namespace

JerkProfile plan_time_optimal(const MotionState& start, double target_position,
                              const MotionLimits& limits) noexcept {
  const MotionState s0 = project_into_limits(start, limits);
  const ProfileFamily family(s0, limits);
  const double d = target_position - s0.position;
  const double vmax = family.vmax();

  // Beyond the ends of the family: the same profile with a cruise at +-vmax in the middle.
  const double d_high = distance(family.through_velocity(vmax, 0.0));
  if (d >= d_high) return family.through_velocity(vmax, (d - d_high) / vmax);
  const double d_low = distance(family.through_velocity(-vmax, 0.0));
  if (d <= d_low) return family.through_velocity(-vmax, (d_low - d) / vmax);

  return solve_monotone(family, d, d_low, d_high);
}

}  // namespace servoloop::control
