// C++ timings of lqr, dlqr, place, c2d (zoh) and one Kalman step (update + predict), with no
// Python in the way, on the problem tools/bench/bench_lti.py writes, so that the C++, Python and
// python-control figures of one run come from the same matrices. Prints one JSON object: the
// median/quartiles per call of repeated timed batches, and the results (K, S, Ad, Bd, the
// Kalman x and P after the given measurement sequence), whose accuracy bench_lti.py judges with
// the same formulas as everyone else's.
//   bench_lti PROBLEM_FILE [--clock cpu|wall] [--batches N] [--min-batches N] [--batch-us T]
//             [--budget-s S]
// --clock cpu (the default) times with this thread's CPU time, so that on a shared machine the
// time the thread spends descheduled does not count; wall uses the monotonic clock.
// PROBLEM_FILE: one matrix per line, "name rows cols v(0,0) v(0,1) ..." (row-major).
#include <Eigen/Dense>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <fstream>
#include <map>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include <time.h>

#include "servoloop/lti/discretize.hpp"
#include "servoloop/lti/observers.hpp"
#include "servoloop/lti/place.hpp"
#include "servoloop/lti/riccati.hpp"

namespace {

using namespace servoloop::lti;
using Clock = std::chrono::steady_clock;

// Keeps the optimizer from discarding the results.
volatile double g_sink = 0.0;

struct Settings {
  bool cpu_clock = true;  ///< CLOCK_THREAD_CPUTIME_ID instead of CLOCK_MONOTONIC for the batches
  int max_batches = 21;
  int min_batches = 5;
  double batch_us = 5000.0;  ///< calls per batch are chosen so a batch lasts about this long [us]
  double budget_s = 3.0;     ///< stop after min_batches once a case has run this long [s]
};

struct Timing {
  double median_us = 0, q1_us = 0, q3_us = 0;  ///< per call [us]
  int batches = 0;
  long calls_per_batch = 0;
};

double elapsed_us(Clock::time_point t0) {
  return std::chrono::duration<double, std::micro>(Clock::now() - t0).count();
}

// Now on the batch clock [us].
double batch_clock_us(const Settings& s) {
  timespec ts{};
  clock_gettime(s.cpu_clock ? CLOCK_THREAD_CPUTIME_ID : CLOCK_MONOTONIC, &ts);
  return 1e6 * static_cast<double>(ts.tv_sec) + 1e-3 * static_cast<double>(ts.tv_nsec);
}

// Linear interpolation between order statistics (numpy.percentile's default), as bench_lti.py.
double quantile(std::vector<double> v, double p) {
  std::sort(v.begin(), v.end());
  const double pos = p * static_cast<double>(v.size() - 1);
  const auto lo = static_cast<std::size_t>(std::floor(pos));
  const std::size_t hi = std::min(lo + 1, v.size() - 1);
  return v[lo] + (pos - static_cast<double>(lo)) * (v[hi] - v[lo]);
}

// Median over batches of the time per call; the batch size is calibrated on one warm call so
// that clock resolution and call overhead are negligible against a batch.
template <class F>
Timing time_batches(F&& f, const Settings& s) {
  f();
  const double t_once = batch_clock_us(s);
  f();
  const double once_us = std::max(batch_clock_us(s) - t_once, 1e-3);
  Timing t;
  t.calls_per_batch = std::max(1L, static_cast<long>(std::ceil(s.batch_us / once_us)));
  std::vector<double> per_call;
  const auto start = Clock::now();
  while (static_cast<int>(per_call.size()) < s.max_batches) {
    const double t0 = batch_clock_us(s);
    for (long i = 0; i < t.calls_per_batch; ++i) f();
    per_call.push_back((batch_clock_us(s) - t0) / static_cast<double>(t.calls_per_batch));
    if (static_cast<int>(per_call.size()) >= s.min_batches && elapsed_us(start) > 1e6 * s.budget_s) break;
  }
  t.batches = static_cast<int>(per_call.size());
  t.median_us = quantile(per_call, 0.5);
  t.q1_us = quantile(per_call, 0.25);
  t.q3_us = quantile(per_call, 0.75);
  return t;
}

std::map<std::string, Matrix> read_problem(const char* path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error(std::string("cannot read ") + path);
  std::map<std::string, Matrix> out;
  std::string line;
  while (std::getline(in, line)) {
    std::istringstream fields(line);
    std::string name;
    Eigen::Index rows = 0, cols = 0;
    if (!(fields >> name >> rows >> cols)) continue;
    Matrix m(rows, cols);
    for (Eigen::Index i = 0; i < rows; ++i)
      for (Eigen::Index j = 0; j < cols; ++j)
        if (!(fields >> m(i, j))) throw std::runtime_error("short row of " + name + " in " + path);
    out[name] = std::move(m);
  }
  return out;
}

const Matrix& need(const std::map<std::string, Matrix>& p, const std::string& name) {
  const auto it = p.find(name);
  if (it == p.end()) throw std::runtime_error("problem file has no " + name);
  return it->second;
}

std::string json(const Matrix& m) {
  std::string s = "[";
  char buf[32];
  for (Eigen::Index i = 0; i < m.rows(); ++i) {
    s += i ? ",[" : "[";
    for (Eigen::Index j = 0; j < m.cols(); ++j) {
      std::snprintf(buf, sizeof buf, "%s%.17g", j ? "," : "", m(i, j));
      s += buf;
    }
    s += "]";
  }
  return s + "]";
}

std::string json(const Timing& t) {
  char buf[160];
  std::snprintf(buf, sizeof buf,
                "{\"median_us\":%.6g,\"q1_us\":%.6g,\"q3_us\":%.6g,\"batches\":%d,\"calls_per_batch\":%ld}",
                t.median_us, t.q1_us, t.q3_us, t.batches, t.calls_per_batch);
  return buf;
}

Settings parse_settings(int argc, char** argv) {
  Settings s;
  for (int i = 2; i + 1 < argc; i += 2) {
    const double v = std::atof(argv[i + 1]);
    if (!std::strcmp(argv[i], "--clock")) s.cpu_clock = std::strcmp(argv[i + 1], "wall") != 0;
    else if (!std::strcmp(argv[i], "--batches")) s.max_batches = static_cast<int>(v);
    else if (!std::strcmp(argv[i], "--min-batches")) s.min_batches = static_cast<int>(v);
    else if (!std::strcmp(argv[i], "--batch-us")) s.batch_us = v;
    else if (!std::strcmp(argv[i], "--budget-s")) s.budget_s = v;
    else throw std::runtime_error(std::string("unknown option ") + argv[i]);
  }
  s.min_batches = std::max(1, std::min(s.min_batches, s.max_batches));
  return s;
}

// One Kalman step per sample of the sequence (update with y_k, predict with u_k), cycling.
// The samples are stored as columns so that each one reaches the filter without a copy.
struct KalmanRun {
  KalmanFilter kf;
  Matrix u_cols, y_cols;
  Eigen::Index k = 0;
  void step() {
    kf.update(y_cols.col(k));
    kf.predict(u_cols.col(k));
    k = (k + 1) % y_cols.cols();
  }
};

int run(int argc, char** argv) {
  const Settings s = parse_settings(argc, argv);
  const auto p = read_problem(argv[1]);
  const Matrix &A = need(p, "A"), &B = need(p, "B"), &Q = need(p, "Q"), &R = need(p, "R");
  const Matrix &Ad = need(p, "Ad"), &C = need(p, "C"), &W = need(p, "W"), &V = need(p, "V");
  const double dt = need(p, "dt")(0, 0);
  const ComplexVector poles = need(p, "poles").row(0).transpose().cast<Complex>();
  const StateSpace sys(A, B);
  auto make_kf = [&] {
    return KalmanRun{KalmanFilter(Ad, B, C, W, V, need(p, "x0").row(0).transpose(), need(p, "P0")),
                     need(p, "U").transpose(), need(p, "Y").transpose()};
  };

  std::map<std::string, Timing> t;
  t["lqr"] = time_batches([&] { g_sink = lqr(A, B, Q, R).K(0, 0); }, s);
  t["dlqr"] = time_batches([&] { g_sink = dlqr(Ad, B, Q, R).K(0, 0); }, s);
  t["place"] = time_batches([&] { g_sink = place(A, B, poles)(0, 0); }, s);
  t["c2d"] = time_batches([&] { g_sink = c2d(sys, dt).A(0, 0); }, s);
  KalmanRun timed = make_kf();
  t["kalman"] = time_batches([&] { timed.step(); g_sink = timed.kf.x()(0); }, s);

  const LqrResult cl = lqr(A, B, Q, R), dl = dlqr(Ad, B, Q, R);
  const StateSpace d = c2d(sys, dt);
  KalmanRun once = make_kf();
  for (Eigen::Index k = 0; k < once.y_cols.cols(); ++k) once.step();
  std::printf("{\"timings\":{");
  const char* sep = "";
  for (const auto& [name, timing] : t) {
    std::printf("%s\"%s\":%s", sep, name.c_str(), json(timing).c_str());
    sep = ",";
  }
  std::printf("},\"results\":{\"lqr_K\":%s,\"lqr_S\":%s,\"dlqr_K\":%s,\"dlqr_S\":%s,\"place_K\":%s,",
              json(cl.K).c_str(), json(cl.S).c_str(), json(dl.K).c_str(), json(dl.S).c_str(),
              json(place(A, B, poles)).c_str());
  std::printf("\"c2d_A\":%s,\"c2d_B\":%s,\"kf_x\":%s,\"kf_P\":%s}}\n", json(d.A).c_str(),
              json(d.B).c_str(), json(once.kf.x()).c_str(), json(once.kf.P()).c_str());
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: bench_lti PROBLEM_FILE [--clock cpu|wall] [--batches N] [--min-batches N] [--batch-us T] "
                         "[--budget-s S]\n(the problem file is written by tools/bench/bench_lti.py)\n");
    return 2;
  }
  try {
    return run(argc, argv);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "bench_lti: %s\n", e.what());
    return 1;
  }
}
