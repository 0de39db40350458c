// PidParams: construction helpers, validation and the option spellings.
#include <array>
#include <cmath>
#include <limits>
#include <sstream>
#include <string>

#include "servoloop/control/pid.hpp"
#include "servoloop/core/error.hpp"

namespace servoloop::control {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
// A window this long is a mistake (seconds of lag at 1 kHz), not a filter.
constexpr Eigen::Index kMaxDerivativeWindow = 1000;

template <typename Enum, std::size_t N>
Enum parse_enum(std::string_view what, std::string_view name,
                const std::array<std::string_view, N>& names) {
  for (std::size_t i = 0; i < N; ++i) {
    if (names[i] == name) return static_cast<Enum>(i);
  }
  std::string accepted;
  for (const auto& n : names) accepted += (accepted.empty() ? "\"" : ", \"") + std::string(n) + "\"";
  throw ConfigError(std::string(what) + " \"" + std::string(name) + "\" is not one of " +
                    accepted);
}

template <typename Enum, std::size_t N>
std::string_view enum_name(Enum value, const std::array<std::string_view, N>& names) noexcept {
  const auto i = static_cast<std::size_t>(value);
  return i < N ? names[i] : std::string_view("?");
}

template <typename Value>
[[noreturn]] void fail(std::string_view field, Eigen::Index axis, const Value& value,
                       std::string_view rule) {
  std::ostringstream os;
  os << "PidParams." << field << '[' << axis << "] = " << value << ": " << rule;
  throw ConfigError(os.str());
}

void check_size(std::string_view field, Eigen::Index size, Eigen::Index n) {
  if (size == n) return;
  std::ostringstream os;
  os << "PidParams." << field << " has " << size << " entries, expected one per axis (" << n
     << ", the size of kp)";
  throw ConfigError(os.str());
}

template <typename Pred>
void check_each(std::string_view field, const Eigen::VectorXd& v, Eigen::Index n, Pred ok,
                std::string_view rule) {
  check_size(field, v.size(), n);
  for (Eigen::Index i = 0; i < n; ++i) {
    if (!ok(v[i])) fail(field, i, v[i], rule);
  }
}

bool finite(double x) { return std::isfinite(x); }
bool non_negative(double x) { return std::isfinite(x) && x >= 0.0; }

void check_pairs(std::string_view lo_name, const Eigen::VectorXd& lo, std::string_view hi_name,
                 const Eigen::VectorXd& hi, Eigen::Index n) {
  check_each(lo_name, lo, n, [](double x) { return !std::isnan(x) && x < kInf; },
             "must be a number below +inf (-inf = unbounded)");
  check_each(hi_name, hi, n, [](double x) { return !std::isnan(x) && x > -kInf; },
             "must be a number above -inf (+inf = unbounded)");
  for (Eigen::Index i = 0; i < n; ++i) {
    if (lo[i] > hi[i]) fail(lo_name, i, lo[i], "must not exceed " + std::string(hi_name));
  }
}

// Options simple-pid does not have would silently break the bit-for-bit promise.
void check_simple_pid(const PidParams& p) {
  const Eigen::Index n = p.size();
  for (Eigen::Index i = 0; i < n; ++i) {
    if (p.b[i] != 1.0) fail("b", i, p.b[i], "compat simple_pid has P on error only (b = 1)");
    if (p.c[i] != 0.0 && p.c[i] != 1.0) {
      fail("c", i, p.c[i], "compat simple_pid differentiates measurement (0) or error (1)");
    }
    if (p.tf_s[i] != 0.0 || p.n_filter[i] != 0.0) {
      fail("tf_s", i, p.tf_s[i], "compat simple_pid has no derivative filter (tf = 0, no N)");
    }
    if (p.derivative[i] != DerivativeMode::kFiltered) {
      fail("derivative", i, to_string(p.derivative[i]), "compat simple_pid differentiates y itself (\"filtered\")");
    }
    if (p.anti_windup[i] != AntiWindup::kNone) {
      fail("anti_windup", i, to_string(p.anti_windup[i]),
           "compat simple_pid clamps I to the output limits itself (anti_windup \"none\")");
    }
    if (p.output_rate_limit[i] != kInf) {
      fail("output_rate_limit", i, p.output_rate_limit[i], "compat simple_pid has no rate limit");
    }
  }
}

}  // namespace

DerivativeMode parse_derivative_mode(std::string_view name) {
  return parse_enum<DerivativeMode>("derivative", name, kDerivativeModeNames);
}
AntiWindup parse_anti_windup(std::string_view name) {
  return parse_enum<AntiWindup>("anti_windup", name, kAntiWindupNames);
}
PidCompat parse_pid_compat(std::string_view name) {
  return name.empty() ? PidCompat::kNone : parse_enum<PidCompat>("compat", name, kCompatNames);
}
std::string_view to_string(DerivativeMode mode) noexcept { return enum_name(mode, kDerivativeModeNames); }
std::string_view to_string(AntiWindup mode) noexcept { return enum_name(mode, kAntiWindupNames); }
std::string_view to_string(PidCompat mode) noexcept { return enum_name(mode, kCompatNames); }

PidParams PidParams::parallel(Eigen::Index n, double dt_s, double kp, double ki, double kd) {
  if (n < 1) throw ConfigError("PidParams: n = " + std::to_string(n) + " axes, expected >= 1");
  return parallel(dt_s, Eigen::VectorXd::Constant(n, kp), Eigen::VectorXd::Constant(n, ki),
                  Eigen::VectorXd::Constant(n, kd));
}

PidParams PidParams::parallel(double dt_s, const Eigen::VectorXd& kp, const Eigen::VectorXd& ki,
                              const Eigen::VectorXd& kd) {
  const Eigen::Index n = kp.size();
  check_size("ki", ki.size(), n);
  check_size("kd", kd.size(), n);
  PidParams p;
  p.dt_s = dt_s;
  p.kp = kp;
  p.ki = ki;
  p.kd = kd;
  p.b = Eigen::VectorXd::Ones(n);
  p.c = Eigen::VectorXd::Zero(n);
  p.tf_s = Eigen::VectorXd::Zero(n);
  p.n_filter = Eigen::VectorXd::Zero(n);
  p.derivative.assign(static_cast<std::size_t>(n), DerivativeMode::kFiltered);
  p.anti_windup.assign(static_cast<std::size_t>(n), AntiWindup::kNone);
  p.tt_s = Eigen::VectorXd::Zero(n);
  p.integral_min = Eigen::VectorXd::Constant(n, -kInf);
  p.integral_max = Eigen::VectorXd::Constant(n, kInf);
  p.output_min = Eigen::VectorXd::Constant(n, -kInf);
  p.output_max = Eigen::VectorXd::Constant(n, kInf);
  p.output_rate_limit = Eigen::VectorXd::Constant(n, kInf);
  p.deadband = Eigen::VectorXd::Zero(n);
  p.wrap = Eigen::Array<bool, Eigen::Dynamic, 1>::Constant(n, false);
  return p;
}

PidParams PidParams::from_standard(Eigen::Index n, double dt_s, double k, double ti_s,
                                   double td_s, double n_filter) {
  if (!(ti_s > 0.0)) {
    throw ConfigError("PidParams::from_standard: Ti = " + std::to_string(ti_s) +
                      " s, expected > 0 (inf = no integral action)");
  }
  if (!(td_s >= 0.0) || !std::isfinite(td_s)) {
    throw ConfigError("PidParams::from_standard: Td = " + std::to_string(td_s) +
                      " s, expected a finite value >= 0");
  }
  PidParams p = parallel(n, dt_s, k, std::isinf(ti_s) ? 0.0 : k / ti_s, k * td_s);
  p.n_filter.setConstant(n_filter);
  return p;
}

void PidParams::validate() const {
  const Eigen::Index n = size();
  if (n < 1) throw ConfigError("PidParams.kp is empty: give one gain per axis (n >= 1)");
  if (!(dt_s > 0.0) || !std::isfinite(dt_s)) {
    throw ConfigError("PidParams.dt_s = " + std::to_string(dt_s) + ": expected a finite period > 0 s");
  }
  check_each("kp", kp, n, finite, "gains must be finite");
  check_each("ki", ki, n, finite, "gains must be finite");
  check_each("kd", kd, n, finite, "gains must be finite");
  check_each("b", b, n, finite, "setpoint weights must be finite");
  check_each("c", c, n, finite, "setpoint weights must be finite");
  check_each("tf_s", tf_s, n, non_negative, "must be finite and >= 0 s (0 = no filter)");
  check_each("n_filter", n_filter, n, non_negative, "must be finite and >= 0 (0 = use tf_s)");
  check_size("derivative", static_cast<Eigen::Index>(derivative.size()), n);
  check_size("anti_windup", static_cast<Eigen::Index>(anti_windup.size()), n);
  check_size("wrap", wrap.size(), n);
  for (Eigen::Index i = 0; i < n; ++i) {
    if (n_filter[i] > 0.0 && tf_s[i] > 0.0) {
      fail("n_filter", i, n_filter[i], "give either tf_s or N (tf = Td/N), not both");
    }
    if (n_filter[i] > 0.0 && kp[i] == 0.0 && kd[i] != 0.0) {
      fail("n_filter", i, n_filter[i], "N needs kp != 0 (Td = kd/kp); give tf_s instead");
    }
  }
  if (derivative_window < 1 || derivative_window > kMaxDerivativeWindow) {
    throw ConfigError("PidParams.derivative_window = " + std::to_string(derivative_window) +
                      ": expected 1.." + std::to_string(kMaxDerivativeWindow) + " samples");
  }
  const double h = dt_s;
  check_each("tt_s", tt_s, n, [h](double x) { return x == 0.0 || (x >= h && !std::isnan(x)); },
             "must be 0 (auto), >= dt_s (shorter tracking oscillates) or inf");
  check_pairs("integral_min", integral_min, "integral_max", integral_max, n);
  check_pairs("output_min", output_min, "output_max", output_max, n);
  check_each("output_rate_limit", output_rate_limit, n, [](double x) { return x > 0.0; },
             "must be > 0 [u/s] (inf = none)");
  check_each("deadband", deadband, n, non_negative, "must be finite and >= 0");
  if (compat == PidCompat::kSimplePid) check_simple_pid(*this);
}

}  // namespace servoloop::control
