// Feedforward (the control discussion's section 4.1): with an exact model and a plant that
// starts where the plan starts, u_ff alone drives the plant along the trajectory. Also the
// per-joint model's terms, the interface a rigid-body model implements, size checks and no
// allocation.
#include <gtest/gtest.h>

#include <Eigen/Core>
#include <cmath>

#include "alloc_counter.hpp"
#include "servoloop/control/feedforward.hpp"
#include "servoloop/control/minimum_jerk_trajectory.hpp"
#include "servoloop/control/scurve_trajectory.hpp"
#include "servoloop/core/error.hpp"

namespace {

using servoloop::ConfigError;
using namespace servoloop::control;
using Eigen::VectorXd;

TEST(PerJointModel, InertiaViscousAndCoulombTerms) {
  PerJointModel m(VectorXd::Constant(3, 2.0), VectorXd::Constant(3, 0.5),
                  VectorXd::Constant(3, 0.1));
  const VectorXd q = VectorXd::Zero(3);
  const VectorXd qd = (VectorXd(3) << -1.0, 0.0, 2.0).finished();
  const VectorXd qdd = (VectorXd(3) << 3.0, 4.0, -1.0).finished();
  VectorXd u(3);
  ASSERT_TRUE(feedforward(m, q, qd, qdd, u));
  EXPECT_DOUBLE_EQ(u[0], 2.0 * 3.0 + 0.5 * -1.0 - 0.1);
  EXPECT_DOUBLE_EQ(u[1], 2.0 * 4.0);  // sign(0) = 0: no Coulomb term at rest
  EXPECT_DOUBLE_EQ(u[2], 2.0 * -1.0 + 0.5 * 2.0 + 0.1);
}

TEST(PerJointModel, SizeMismatchIsRefusedAndParametersValidated) {
  PerJointModel m(VectorXd::Ones(2), VectorXd::Zero(2), VectorXd::Zero(2));
  VectorXd u = VectorXd::Constant(2, 7.0);
  EXPECT_FALSE(feedforward(m, VectorXd::Zero(3), VectorXd::Zero(2), VectorXd::Zero(2), u));
  EXPECT_FALSE(feedforward(m, VectorXd::Zero(2), VectorXd::Zero(2), VectorXd::Zero(2),
                           u.head(1)));
  EXPECT_EQ(u[0], 7.0);  // untouched
  EXPECT_THROW(PerJointModel(VectorXd::Ones(2), VectorXd::Zero(3), VectorXd::Zero(2)), ConfigError);
  EXPECT_THROW(PerJointModel(VectorXd::Ones(2), VectorXd::Zero(2), -VectorXd::Ones(2)), ConfigError);
  EXPECT_THROW(PerJointModel(VectorXd(), VectorXd(), VectorXd()), ConfigError);
}

// A pendulum of mass m on a massless rod of length l with viscous friction b: configuration-
// dependent, as a rigid-body model would be. M(q) qdd + b qd + m g l sin q = tau.
class Pendulum final : public InverseDynamicsModel {
 public:
  Eigen::Index dof() const noexcept override { return 1; }
  void inverse_dynamics(const Eigen::Ref<const VectorXd>& q, const Eigen::Ref<const VectorXd>& qd,
                        const Eigen::Ref<const VectorXd>& qdd,
                        Eigen::Ref<VectorXd> tau) noexcept override {
    tau[0] = kM * kL * kL * qdd[0] + kB * qd[0] + kM * kG * kL * std::sin(q[0]);
  }
  // Forward dynamics of the same plant.
  static double acceleration(double q, double qd, double tau) {
    return (tau - kB * qd - kM * kG * kL * std::sin(q)) / (kM * kL * kL);
  }
  static constexpr double kM = 1.5, kL = 0.4, kB = 0.2, kG = 9.81;
};

// Integrates the plant qdd = plant(q, qd, u) under u_ff(t) from the trajectory alone (RK4,
// u_ff evaluated at each stage's time); returns the worst position error against the plan.
template <typename Plant>
double open_loop_error(InverseDynamicsModel& model, Plant plant, const Trajectory& tr, double dt) {
  VectorXd q(1), qd(1), qdd(1), u(1);
  const auto u_at = [&](double t) {
    const auto s = tr.sample(t);
    q[0] = s.position;
    qd[0] = s.velocity;
    qdd[0] = s.acceleration;
    feedforward(model, q, qd, qdd, u);
    return u[0];
  };
  const auto s0 = tr.sample(0.0);
  double x = s0.position, v = s0.velocity, worst = 0.0;
  for (double t = 0.0; t < tr.duration(); t += dt) {
    const double u0 = u_at(t), um = u_at(t + dt / 2), u1 = u_at(t + dt);
    const double k1x = v, k1v = plant(x, v, u0);
    const double k2x = v + dt / 2 * k1v, k2v = plant(x + dt / 2 * k1x, k2x, um);
    const double k3x = v + dt / 2 * k2v, k3v = plant(x + dt / 2 * k2x, k3x, um);
    const double k4x = v + dt * k3v, k4v = plant(x + dt * k3x, k4x, u1);
    x += dt / 6 * (k1x + 2 * k2x + 2 * k3x + k4x);
    v += dt / 6 * (k1v + 2 * k2v + 2 * k3v + k4v);
    worst = std::max(worst, std::abs(x - tr.sample(t + dt).position));
  }
  return worst;
}

TEST(Feedforward, AnExactModelAloneTracksTheTrajectory) {
  Pendulum model;
  const auto mj = MinimumJerkTrajectory::from_limits(0.0, 1.2, {2.0, 8.0, 60.0});
  EXPECT_LT(open_loop_error(model, Pendulum::acceleration, mj, 1e-3), 1e-9);
  // A model that misses gravity does not: what it misses is left to the feedback.
  PerJointModel no_gravity(VectorXd::Constant(1, Pendulum::kM * Pendulum::kL * Pendulum::kL),
                           VectorXd::Constant(1, Pendulum::kB), VectorXd::Zero(1));
  EXPECT_GT(open_loop_error(no_gravity, Pendulum::acceleration, mj, 1e-3), 0.1);
}

TEST(Feedforward, PerJointModelDrivesItsOwnPlantAlongAnSCurve) {
  // Plant M qdd + b qd = u. (Coulomb friction is left out here: its step at rest would test
  // the integrator, not the feedforward; its term is checked above.)
  const double m = 0.3, b = 0.05;
  PerJointModel model(VectorXd::Constant(1, m), VectorXd::Constant(1, b), VectorXd::Zero(1));
  const auto plant = [&](double, double qd, double u) { return (u - b * qd) / m; };
  const SCurveTrajectory s(0.0, 2.0, {1.0, 3.0, 30.0});
  // The acceleration has corners, so RK4 is only second order here: 1e-4 s is plenty.
  EXPECT_LT(open_loop_error(model, plant, s, 1e-4), 1e-6);
}

TEST(Feedforward, AllocatesNothing) {
  PerJointModel model(VectorXd::Ones(12), VectorXd::Ones(12), VectorXd::Ones(12));
  InverseDynamicsModel& m = model;
  const VectorXd q = VectorXd::LinSpaced(12, -1, 1);
  VectorXd u(12);
  double sink = 0.0;
  servoloop::test::AllocationGuard g;
  for (int k = 0; k < 1000; ++k) {
    feedforward(m, q, q, q, u);
    sink += u.sum();
  }
  EXPECT_EQ(g.count(), 0u);
  EXPECT_TRUE(std::isfinite(sink));
}

}  // namespace
