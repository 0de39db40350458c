// ns per Pid step in C++: a 1-axis Pid through the scalar overload and a 12-axis Pid through
// the vector overload, each with a filtered derivative, back-calculation and output limits.
// Prints one JSON object per case: {"case": ..., "axes": n, "ns_per_step_median": ..., ...}.
// Usually run by tools/bench/bench_pid.py, which adds the Python and simple-pid figures.
//   bench_pid [--repeats R] [--steps S]
#include <Eigen/Core>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <vector>

#include "servoloop/control/pid.hpp"

namespace {

using servoloop::control::AntiWindup;
using servoloop::control::Pid;
using servoloop::control::PidParams;

// Keeps the optimizer from discarding the results.
volatile double g_sink = 0.0;

PidParams bench_params(Eigen::Index n) {
  PidParams p = PidParams::from_standard(n, 0.001, 5.0, 0.5, 0.1, 10.0);
  p.anti_windup.assign(static_cast<std::size_t>(n), AntiWindup::kBackCalculation);
  p.output_min.setConstant(-1.2);
  p.output_max.setConstant(1.2);
  return p;
}

template <typename Step>
std::vector<double> time_runs(int repeats, int steps, Step step) {
  std::vector<double> ns;
  for (int rep = 0; rep < repeats; ++rep) {
    const auto t0 = std::chrono::steady_clock::now();
    for (int k = 0; k < steps; ++k) step(k);
    const auto t1 = std::chrono::steady_clock::now();
    ns.push_back(std::chrono::duration<double, std::nano>(t1 - t0).count() / steps);
  }
  std::sort(ns.begin(), ns.end());
  return ns;
}

void report(const char* name, Eigen::Index axes, const std::vector<double>& ns) {
  std::printf("{\"case\": \"%s\", \"axes\": %ld, \"ns_per_step_median\": %.2f, "
              "\"ns_per_step_min\": %.2f, \"ns_per_step_max\": %.2f, \"repeats\": %zu}\n",
              name, static_cast<long>(axes), ns[ns.size() / 2], ns.front(), ns.back(), ns.size());
}

}  // namespace

int main(int argc, char** argv) {
  int repeats = 21, steps = 200000;
  for (int i = 1; i + 1 < argc; i += 2) {
    if (std::strcmp(argv[i], "--repeats") == 0) repeats = std::max(1, std::atoi(argv[i + 1]));
    if (std::strcmp(argv[i], "--steps") == 0) steps = std::max(1, std::atoi(argv[i + 1]));
  }
  // Inputs precomputed so that the loop times the controller, not sin().
  constexpr int kTable = 4096;
  std::vector<double> y_table(kTable);
  for (int k = 0; k < kTable; ++k) y_table[k] = 0.8 * std::sin(0.01 * k);

  Pid scalar(bench_params(1));
  report("cpp_scalar", 1, time_runs(repeats, steps, [&](int k) {
           g_sink = scalar.update(1.0, y_table[k & (kTable - 1)]);
         }));

  constexpr Eigen::Index kAxes = 12;
  Pid vector(bench_params(kAxes));
  Eigen::VectorXd r = Eigen::VectorXd::Ones(kAxes), y(kAxes);
  report("cpp_12_axis", kAxes, time_runs(repeats, steps, [&](int k) {
           y.setConstant(y_table[k & (kTable - 1)]);
           g_sink = vector.update(r, y)[kAxes - 1];
         }));
  return 0;
}
