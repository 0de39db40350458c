#pragma once
// PID for n axes in the discretization of Astrom & Wittenmark, Computer-Controlled Systems (PID
// listing): P = kp (b r - y); D = ad D + bd ((c r - y) - (c r_old - y_old)), ad = Tf/(Tf + h),
// bd = kd/(Tf + h); v = P + I + D + feedforward; u = sat(v); I += ki h (r - y) + (h/Tt)(u - v).
// Keeping that listing exact lets tests compare with the literature's numbers, not our own.
// Every option is per axis (the diagonal Kp, Ki, Kd of the textbook form); sizes are fixed at
// construction and update() is noexcept and allocation-free. docs/pid.md explains each option.
#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <string_view>
#include <vector>

namespace servoloop::control {

/// Where the D term comes from.
enum class DerivativeMode : std::uint8_t {
  kFiltered,       ///< backward difference through a first-order filter, time constant tf
  kMovingAverage,  ///< mean of the last derivative_window backward differences
  kMeasured,       ///< a measured velocity passed to update() (no differentiation of y)
};

/// How the integrator is kept from winding up while the output saturates.
enum class AntiWindup : std::uint8_t {
  kNone,             ///< integrate always
  kClamp,            ///< conditional integration: stop while the increment pushes into the limit
  kBackCalculation,  ///< I += (h/Tt)(u - v): the integrator tracks the actuator
};

/// Arithmetic the controller reproduces.
enum class PidCompat : std::uint8_t {
  kNone,       ///< Astrom & Wittenmark's listing
  kSimplePid,  ///< the simple-pid package (PID.__call__ with dt), bit for bit
};

/// Spelling of each DerivativeMode, indexed by its value (Python and the daemon config).
inline constexpr std::array<std::string_view, 3> kDerivativeModeNames{"filtered", "moving_average",
                                                                      "measured"};
/// Spelling of each AntiWindup, indexed by its value.
inline constexpr std::array<std::string_view, 3> kAntiWindupNames{"none", "clamp", "back_calculation"};
/// Spelling of each PidCompat, indexed by its value.
inline constexpr std::array<std::string_view, 2> kCompatNames{"none", "simple_pid"};

/// Parses "filtered", "moving_average", "measured".
DerivativeMode parse_derivative_mode(std::string_view name);  // throws ConfigError
/// "none", "clamp", "back_calculation".
AntiWindup parse_anti_windup(std::string_view name);  // throws ConfigError
/// "none" (or empty), "simple_pid".
PidCompat parse_pid_compat(std::string_view name);  // throws ConfigError
/// The spelling parse_derivative_mode() accepts.
std::string_view to_string(DerivativeMode mode) noexcept;
/// The spelling parse_anti_windup() accepts.
std::string_view to_string(AntiWindup mode) noexcept;
/// The spelling parse_pid_compat() accepts.
std::string_view to_string(PidCompat mode) noexcept;

/// Immutable parameters of a Pid; every vector has one entry per axis. Units: y and r in the
/// measurement's unit [y], the output in the actuator's unit [u], times in seconds.
struct PidParams {
  double dt_s = 0.0;       ///< sample period h [s]
  Eigen::VectorXd kp;      ///< proportional gain [u/y]
  Eigen::VectorXd ki;      ///< integral gain [u/(y s)]
  Eigen::VectorXd kd;      ///< derivative gain [u s/y]
  Eigen::VectorXd b;       ///< setpoint weight of P (1 = error, 0 = measurement only)
  Eigen::VectorXd c;       ///< setpoint weight of D (0 = derivative on measurement, 1 = on error)
  Eigen::VectorXd tf_s;    ///< derivative filter time constant Tf [s]; 0 = plain difference
  Eigen::VectorXd n_filter;  ///< N > 0 sets Tf = Td/N = kd/(kp N) (overrides tf_s); 0 = unused
  std::vector<DerivativeMode> derivative;  ///< D source per axis
  Eigen::Index derivative_window = 3;      ///< samples averaged by kMovingAverage axes
  std::vector<AntiWindup> anti_windup;     ///< strategy per axis
  Eigen::VectorXd tt_s;    ///< tracking time Tt [s]; 0 = auto: sqrt(Ti Td), Ti if Td = 0
  Eigen::VectorXd integral_min;  ///< lower bound of I [u]; -inf = unbounded
  Eigen::VectorXd integral_max;  ///< upper bound of I [u]; +inf = unbounded
  Eigen::VectorXd output_min;    ///< lower output limit [u]; -inf = none
  Eigen::VectorXd output_max;    ///< upper output limit [u]; +inf = none
  Eigen::VectorXd output_rate_limit;  ///< |du/dt| limit [u/s]; +inf = none
  Eigen::VectorXd deadband;      ///< dead zone on r - y for P and I [y]; 0 = none
  Eigen::Array<bool, Eigen::Dynamic, 1> wrap;  ///< continuous joint: errors wrapped to [-pi, pi]
  PidCompat compat = PidCompat::kNone;         ///< arithmetic to reproduce

  /// n axes with the same parallel gains and default options (no limits, no filter).
  static PidParams parallel(Eigen::Index n, double dt_s, double kp, double ki = 0.0,
                            double kd = 0.0);
  /// Per-axis parallel gains (equal sizes) and default options.
  static PidParams parallel(double dt_s, const Eigen::VectorXd& kp, const Eigen::VectorXd& ki,
                            const Eigen::VectorXd& kd);
  /// Standard form K (1 + 1/(Ti s) + Td s) for n axes: kp = K, ki = K/Ti (Ti = inf: no
  /// integral), kd = K Td; n_filter = N > 0 filters the derivative with Tf = Td/N.
  static PidParams from_standard(Eigen::Index n, double dt_s, double k, double ti_s, double td_s,
                                 double n_filter = 0.0);

  /// Number of axes (size of kp).
  Eigen::Index size() const noexcept { return kp.size(); }
  /// Throws ConfigError naming the first bad field and axis and what would be accepted.
  void validate() const;
};

/// Discrete PID over n axes. Construction and set-up throw ConfigError; update(), reset(),
/// set_manual(), set_auto() and set_gains() are noexcept and allocate nothing.
class Pid {
 public:
  using Vector = Eigen::VectorXd;
  using VectorRef = Eigen::Ref<const Eigen::VectorXd>;

  /// Validates params (ConfigError) and sizes all state once.
  explicit Pid(PidParams params);

  /// Number of axes.
  Eigen::Index size() const noexcept { return params_.size(); }
  /// Sample period h [s].
  double dt_s() const noexcept { return params_.dt_s; }
  /// Parameters as constructed, with the gains of the last set_gains().
  const PidParams& params() const noexcept { return params_; }
  /// Derivative filter time constant in use per axis [s] (tf_s, or Td/N).
  const Vector& tf_s() const noexcept { return tf_s_; }
  /// Tracking time in use per axis [s] (inf when there is nothing to track).
  const Vector& tt_s() const noexcept { return tt_s_; }

  /// One step of a 1-axis Pid; returns the command [u]. Size mismatch or a non-finite input:
  /// the last command is returned unchanged and fault() latches.
  double update(double r, double y, double feedforward = 0.0) noexcept;
  /// As above with a measured velocity [y/s] for kMeasured axes.
  double update(double r, double y, double feedforward, double velocity) noexcept;
  /// One step for all axes: setpoint r [y], measurement y [y]; returns the commands [u].
  const Vector& update(const VectorRef& r, const VectorRef& y) noexcept;
  /// As above with a feedforward [u] added before saturation.
  const Vector& update(const VectorRef& r, const VectorRef& y, const VectorRef& feedforward) noexcept;
  /// As above with a measured velocity [y/s] (read by kMeasured axes only).
  const Vector& update(const VectorRef& r, const VectorRef& y, const VectorRef& feedforward,
                       const VectorRef& velocity) noexcept;

  /// Forget integrator, filters, previous samples and the fault; the next output is not rate
  /// limited against anything but zero and has no derivative kick. The mode is kept.
  void reset() noexcept;
  /// True once an update saw a non-finite or wrongly sized input; cleared by reset().
  bool fault() const noexcept { return fault_; }

  /// Manual mode: output u [u] (saturated) from now on; the integrator tracks it so that
  /// set_auto() continues without a step. False (and no change) for a non-finite or
  /// wrongly sized u.
  bool set_manual(const VectorRef& u) noexcept;
  /// set_manual for a 1-axis Pid.
  bool set_manual(double u) noexcept;
  /// Back to automatic; bumpless (in simple_pid compat: its set_auto_mode(True, u)).
  void set_auto() noexcept;
  /// True in manual mode.
  bool manual() const noexcept { return manual_; }

  /// New parallel gains at run time; the integrator absorbs the step the new P and D would
  /// make on the last sample, so the output is continuous. False (and no change) for
  /// non-finite values, wrong sizes, or N filtering with kp = 0 and kd != 0.
  bool set_gains(const VectorRef& kp, const VectorRef& ki, const VectorRef& kd) noexcept;

  /// Last command per axis [u].
  const Vector& output() const noexcept { return u_; }
  /// Last P term per axis [u].
  const Vector& proportional() const noexcept { return p_; }
  /// Integrator state per axis [u] (already updated for the next sample, as in the listing).
  const Vector& integral() const noexcept { return i_; }
  /// Last D term per axis [u].
  const Vector& derivative() const noexcept { return d_; }

 private:
  void resolve_coefficients() noexcept;
  void clear_state() noexcept;
  bool inputs_valid(const VectorRef& r, const VectorRef& y, const double* ff,
                    const double* velocity, Eigen::Index ff_size, Eigen::Index v_size) const noexcept;
  const Vector& step(const VectorRef& r, const VectorRef& y, const double* ff,
                     const double* velocity, Eigen::Index ff_size, Eigen::Index v_size) noexcept;
  void step_axis(Eigen::Index i, double r, double y, double ff, double velocity) noexcept;
  void step_axis_simple_pid(Eigen::Index i, double r, double y, double ff) noexcept;
  double error(Eigen::Index i, double r, double y) const noexcept;
  double derivative_delta(Eigen::Index i, double r, double y) const noexcept;
  double derivative_term(Eigen::Index i, double r, double y, double velocity) noexcept;
  double constrain(Eigen::Index i, double v) const noexcept;
  void integrate(Eigen::Index i, double e, double u, double v) noexcept;
  double clamp_integral(Eigen::Index i, double value) const noexcept;

  PidParams params_;
  bool needs_velocity_ = false;  // some axis is kMeasured
  // Coefficients derived from the gains (recomputed by set_gains).
  Vector tf_s_, tt_s_, ad_, bf_, bi_, a0_;
  // Dynamic state; d_state_ is the filtered derivative [y/s], d_base_ the one D last used.
  Vector i_, d_state_, r_old_, y_old_, u_, p_, d_, ff_last_, ep_last_, d_base_;
  Eigen::MatrixXd window_;  // n x derivative_window backward differences [y/s]
  Eigen::Index window_pos_ = 0, window_count_ = 0;
  Vector u_manual_;
  bool first_ = true, fault_ = false, manual_ = false;
};

}  // namespace servoloop::control
