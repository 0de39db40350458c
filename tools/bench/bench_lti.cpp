// C++ timings of the lti designs and one Kalman step (no Python in the way). Build target
// bench_lti (see tools/bench/README or the lti report): links servoloop_lti.
#include <Eigen/Dense>
#include <chrono>
#include <cstdio>
#include <random>

#include "servoloop/lti/discretize.hpp"
#include "servoloop/lti/observers.hpp"
#include "servoloop/lti/place.hpp"
#include "servoloop/lti/riccati.hpp"

using namespace servoloop::lti;

namespace {

template <class F>
double best_us(F&& f, int repeat) {
  double best = 1e300;
  for (int i = 0; i < repeat; ++i) {
    const auto t0 = std::chrono::steady_clock::now();
    f();
    const auto t1 = std::chrono::steady_clock::now();
    best = std::min(best, std::chrono::duration<double, std::micro>(t1 - t0).count());
  }
  return best;
}

}  // namespace

int main(int argc, char** argv) {
  const Eigen::Index n = argc > 1 ? std::atoi(argv[1]) : 10, m = 2;
  std::mt19937 rng(0);
  std::normal_distribution<double> N01;
  Matrix A(n, n), B(n, m);
  for (Eigen::Index i = 0; i < A.size(); ++i) A(i) = N01(rng);
  for (Eigen::Index i = 0; i < B.size(); ++i) B(i) = N01(rng);
  const Matrix Q = Matrix::Identity(n, n), R = Matrix::Identity(m, m);
  const Matrix Ad = A / (0.6 * A.eigenvalues().cwiseAbs().maxCoeff());
  ComplexVector p(n);
  for (Eigen::Index i = 0; i < n; ++i) p(i) = -1.0 - 2.0 * static_cast<double>(i) / static_cast<double>(n);
  const StateSpace s(A, B);
  Matrix C = Matrix::Zero(1, n);
  C(0, 0) = 1;
  KalmanFilter kf(Ad, B, C, 1e-3 * Q, Matrix::Identity(1, 1), Vector::Zero(n), Q);
  const Vector y = Vector::Zero(1), u = Vector::Zero(m);
  volatile double sink = 0;
  std::printf("n=%ld m=%ld, best of 200 [us]\n", static_cast<long>(n), static_cast<long>(m));
  std::printf("lqr          %10.1f\n", best_us([&] { sink = lqr(A, B, Q, R).K(0, 0); }, 200));
  std::printf("dlqr         %10.1f\n", best_us([&] { sink = dlqr(Ad, B, Q, R).K(0, 0); }, 200));
  std::printf("place        %10.1f\n", best_us([&] { sink = place(A, B, p)(0, 0); }, 200));
  std::printf("c2d zoh      %10.1f\n", best_us([&] { sink = c2d(s, 0.01).A(0, 0); }, 200));
  std::printf("kalman step  %10.3f\n", best_us([&] { kf.update(y); kf.predict(u); }, 2000));
  (void)sink;
  return 0;
}
