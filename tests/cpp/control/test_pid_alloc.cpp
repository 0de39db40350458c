// A 12-axis Pid with every option switched on allocates nothing in update(), set_gains(),
// set_manual()/set_auto() or reset(): counted by the malloc/new interposer (which sees the
// library's code too) and, for the Eigen code compiled here, by EIGEN_RUNTIME_NO_MALLOC with
// an eigen_assert that counts instead of being compiled out in Release builds (both set for
// this whole test binary by CMake: cpp/src/core/eigen_checks.hpp).
#include <gtest/gtest.h>

#include <Eigen/Core>
#include <cmath>
#include <cstdint>
#include <limits>

#include "alloc_counter.hpp"
#include "eigen_assert_counter.hpp"
#include "servoloop/control/pid.hpp"
#include "servoloop/control/pid_controller.hpp"

namespace {

using servoloop::control::AntiWindup;
using servoloop::control::DerivativeMode;
using servoloop::control::Pid;
using servoloop::control::PidParams;

constexpr Eigen::Index kAxes = 12;

PidParams everything_on() {
  PidParams p = PidParams::from_standard(kAxes, 0.001, 5.0, 0.5, 0.1, 10.0);
  for (Eigen::Index i = 0; i < kAxes; ++i) {
    const auto k = static_cast<std::size_t>(i);
    p.derivative[k] = static_cast<DerivativeMode>(i % 3);
    p.anti_windup[k] = static_cast<AntiWindup>(i % 3);
    p.wrap[i] = i % 2 == 0;
  }
  p.derivative_window = 5;
  p.output_min.setConstant(-1.2);
  p.output_max.setConstant(1.2);
  p.integral_min.setConstant(-0.8);
  p.integral_max.setConstant(0.8);
  p.output_rate_limit.setConstant(500.0);
  p.deadband.setConstant(1e-3);
  p.c.setConstant(0.5);
  p.b.setConstant(0.8);
  return p;
}

TEST(PidAlloc, EigenMallocCheckIsLive) {
  // Negative control: the Eigen check must fire here, or the zero below would prove nothing.
  const std::uint64_t before = servoloop::test::eigen_assert_failures();
  Eigen::internal::set_is_malloc_allowed(false);
  Eigen::VectorXd v(kAxes);
  Eigen::internal::set_is_malloc_allowed(true);
  v.setZero();
  EXPECT_GT(servoloop::test::eigen_assert_failures(), before);
  if (!servoloop::test::malloc_is_counted()) {
    GTEST_SKIP() << "sanitizer build: malloc is not interposed (operator new still is)";
  }
  servoloop::test::AllocationGuard guard;
  Eigen::VectorXd w(kAxes);
  w.setZero();
  EXPECT_GT(guard.count(), 0u);  // and the interposer sees Eigen's malloc
}

TEST(PidAlloc, TwelveAxisUpdateAllocatesNothing) {
  Pid pid(everything_on());
  Eigen::VectorXd r = Eigen::VectorXd::Zero(kAxes), y = r, ff = r, v = r;
  // Ref<const VectorXd> of an expression (kp * 1.5) would make a temporary: pass vectors.
  const Eigen::VectorXd kp = 1.5 * pid.params().kp, ki = pid.params().ki, kd = pid.params().kd;
  Eigen::VectorXd u_manual = Eigen::VectorXd::Constant(kAxes, 0.3);
  double checksum = 0.0;
  const std::uint64_t eigen_before = servoloop::test::eigen_assert_failures();
  {
    servoloop::test::AllocationGuard guard;
    Eigen::internal::set_is_malloc_allowed(false);
    for (int k = 0; k < 5000; ++k) {
      const double t = 0.001 * k;
      r.setConstant(k < 2500 ? 1.0 : -3.5);
      y = (0.5 * r).array() + std::sin(7.0 * t);
      v.setConstant(std::cos(7.0 * t));
      ff.setConstant(0.1 * std::sin(t));
      const Eigen::VectorXd& u = pid.update(r, y, ff, v);
      checksum += u.sum();
      if (k == 1000) pid.set_gains(kp, ki, kd);
      if (k == 2000) pid.set_manual(u_manual);
      if (k == 2100) pid.set_auto();
      if (k == 3000) pid.reset();
      if (k == 4000) pid.update(r, y);  // missing velocity: a fault, not an allocation
    }
    Eigen::internal::set_is_malloc_allowed(true);
    EXPECT_EQ(guard.count(), 0u);
  }
  EXPECT_EQ(servoloop::test::eigen_assert_failures(), eigen_before);
  EXPECT_TRUE(std::isfinite(checksum));
  EXPECT_TRUE(pid.fault());
}

TEST(PidAlloc, ControllerUpdateAllocatesNothing) {
  servoloop::control::PidControllerOptions options;
  options.dt_s = 0.001;
  options.joints.resize(kAxes);
  for (auto& j : options.joints) {
    j.kp = 20.0;
    j.ki = 5.0;
    j.kd = 0.5;
    j.torque_limit_nm = 3.0;
    j.anti_windup = AntiWindup::kBackCalculation;
  }
  servoloop::control::PidController controller(options);
  std::vector<servoloop::JointState> states(kAxes);
  std::vector<servoloop::Setpoint> setpoints(kAxes);
  std::vector<servoloop::JointCommand> commands(kAxes);
  {
    servoloop::test::AllocationGuard guard;
    Eigen::internal::set_is_malloc_allowed(false);
    for (int k = 0; k < 2000; ++k) {
      for (auto& s : setpoints) s.position_rad = 0.001 * k;
      controller.update(states, setpoints, commands);
    }
    controller.reset();
    Eigen::internal::set_is_malloc_allowed(true);
    EXPECT_EQ(guard.count(), 0u);
  }
  EXPECT_GT(commands[0].torque_nm, 0.0);
}

}  // namespace
