#include "servoloop/lti/response.hpp"

#include <gtest/gtest.h>

#include <cmath>

using namespace servoloop::lti;

namespace {

StateSpace second_order(double wn, double zeta) {
  Matrix A(2, 2), B(2, 1), C(1, 2);
  A << 0, 1, -wn * wn, -2 * zeta * wn;
  B << 0, wn * wn;
  C << 1, 0;
  return StateSpace(A, B, C);
}

}  // namespace

TEST(Response, LsimIsExactForHeldInputs) {
  Matrix A(2, 2), B(2, 1), C(1, 2);
  A << 0, 1, 0, 0;
  B << 0, 1;
  C << 1, 0;
  const StateSpace s(A, B, C);
  const Eigen::Index N = 11;
  const Vector t = Vector::LinSpaced(N, 0.0, 2.0);
  const Matrix U = Matrix::Ones(N, 1);
  const SimulationResult r = lsim(s, U, t);
  for (Eigen::Index k = 0; k < N; ++k) {
    EXPECT_NEAR(r.y(k, 0), t(k) * t(k) / 2, 1e-14);
    EXPECT_NEAR(r.x(k, 1), t(k), 1e-14);
  }
  // Non-uniform grid: same exact values.
  Vector t2(4);
  t2 << 0, 0.1, 0.7, 2.0;
  const SimulationResult r2 = lsim(s, Matrix::Ones(4, 1), t2);
  EXPECT_NEAR(r2.y(3, 0), 2.0, 1e-14);
  EXPECT_THROW(lsim(s, Matrix::Ones(3, 1), t2), servoloop::ConfigError);
}

TEST(Response, LsimDiscreteRecursion) {
  const StateSpace d(Matrix::Constant(1, 1, 0.5), Matrix::Ones(1, 1), {}, {}, 0.1);
  const SimulationResult r = lsim(d, Matrix::Ones(3, 1), Vector::LinSpaced(3, 0, 0.2));
  EXPECT_DOUBLE_EQ(r.y(1, 0), 1.0);
  EXPECT_DOUBLE_EQ(r.y(2, 0), 1.5);
}

TEST(Response, StepInfoFirstOrderClosedForm) {
  const StateSpace s(Matrix::Constant(1, 1, -1.0), Matrix::Ones(1, 1));
  const StepInfo i = step_info(s);
  EXPECT_NEAR(i.rise_time, std::log(9.0), 1e-9);       // from 1 - e^-t = 0.1 to 0.9
  EXPECT_NEAR(i.settling_time, std::log(50.0), 1e-9);  // e^-t = 0.02
  EXPECT_NEAR(i.steady_state_value, 1.0, 1e-15);
  EXPECT_EQ(i.overshoot, 0.0);
  EXPECT_EQ(i.undershoot, 0.0);
  EXPECT_NEAR(i.peak, 1.0, 1e-15);
  EXPECT_TRUE(std::isinf(i.peak_time));  // approached, never reached
  EXPECT_NEAR(i.settling_min, 0.9, 1e-9);
  EXPECT_NEAR(i.settling_max, 1.0, 1e-15);
}

TEST(Response, StepInfoSecondOrderClosedForm) {
  const double wn = 2.0, zeta = 0.5;
  const StepInfo i = step_info(second_order(wn, zeta));
  const double wd = wn * std::sqrt(1 - zeta * zeta);
  const double os = std::exp(-M_PI * zeta / std::sqrt(1 - zeta * zeta));
  EXPECT_NEAR(i.peak_time, M_PI / wd, 1e-9);
  EXPECT_NEAR(i.peak, 1 + os, 1e-12);
  EXPECT_NEAR(i.overshoot, 100 * os, 1e-9);
  EXPECT_NEAR(i.settling_max, 1 + os, 1e-12);
  EXPECT_NEAR(i.steady_state_value, 1.0, 1e-14);
  // Settling: the last time |y - 1| = 0.02 is a point of the response where it holds exactly.
  const double ts = i.settling_time;
  const double y_ts = 1 - std::exp(-zeta * wn * ts) *
                              (std::cos(wd * ts) + zeta / std::sqrt(1 - zeta * zeta) * std::sin(wd * ts));
  EXPECT_NEAR(std::abs(y_ts - 1), 0.02, 1e-10);
}

TEST(Response, StepInfoRejectsUnstable) {
  EXPECT_THROW(step_info(StateSpace(Matrix::Constant(1, 1, 0.5), Matrix::Ones(1, 1))), DesignError);
}
