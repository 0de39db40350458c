// Every per-cycle call of the dynamics area allocates nothing: counted by the malloc/new
// interposer (which sees the library's code) and, for the Eigen code compiled here, by
// EIGEN_RUNTIME_NO_MALLOC with an eigen_assert that counts instead of vanishing in Release (both
// set for this whole test binary by CMake: cpp/src/core/eigen_checks.hpp).
#include <gtest/gtest.h>

#include <array>
#include <cstdint>
#include <memory>
#include <vector>

#include "alloc_counter.hpp"
#include "servoloop/control/drive_side_controller.hpp"
#include "eigen_assert_counter.hpp"
#include "servoloop/dynamics/feedback_linearization.hpp"
#include "servoloop/dynamics/joint_controllers.hpp"
#include "servoloop/dynamics/rigid_body_dynamics.hpp"

namespace {

using namespace servoloop::dynamics;
using servoloop::test::AllocationGuard;
using Vec = Eigen::VectorXd;

struct NoMalloc {
  NoMalloc() { Eigen::internal::set_is_malloc_allowed(false); }
  ~NoMalloc() { Eigen::internal::set_is_malloc_allowed(true); }
};

TEST(DynamicsAlloc, CheckIsLive) {
  const std::uint64_t before = servoloop::test::eigen_assert_failures();
  {
    NoMalloc guard;
    Vec v(6);
    v.setZero();
  }
  EXPECT_GT(servoloop::test::eigen_assert_failures(), before);
  if (!servoloop::test::malloc_is_counted()) GTEST_SKIP() << "sanitizer build: malloc not interposed";
  AllocationGuard g;
  Data d(Model::from_urdf_file(std::string(SERVOLOOP_TEST_DATA) + "/urdf/mixed6.urdf"));
  EXPECT_GT(g.count(), 0u);
}

TEST(DynamicsAlloc, AlgorithmsAndControllersAllocateNothing) {
  const Model model = Model::from_urdf_file(std::string(SERVOLOOP_TEST_DATA) + "/urdf/mixed6.urdf");
  Data data(model);
  const Vec q = Vec::LinSpaced(6, -1.0, 1.0), qd = Vec::LinSpaced(6, 0.5, -0.5), qdd = Vec::Constant(6, 0.3);
  Matrix6X jac(6, 6);
  ComputedTorque ct(model, Vec::Constant(6, 100.0), Vec::Constant(6, 20.0));
  GravityPd pd(model, Vec::Constant(6, 10.0), Vec::Constant(6, 1.0));
  RigidBodyDynamics id(model);
  Vec u(6);
  ComputedTorqueController adapter(model, Vec::Constant(6, 1.0), Vec::Constant(6, 1.0), Vec::Constant(6, 50.0));
  // drive_position with the inverse-dynamics feedforward, the daemon's drive-side controller.
  servoloop::control::DriveSideController drive_side(
      servoloop::CommandMode::kPosition, std::vector<servoloop::control::DriveSideJoint>(6, {100.0, 2.0, 50.0}),
      servoloop::control::Feedforward::kInverseDynamics, std::make_unique<RigidBodyDynamics>(model));
  std::array<servoloop::JointState, 6> states{};
  std::array<servoloop::Setpoint, 6> setpoints{};
  std::array<servoloop::JointCommand, 6> commands{};
  FeedbackLinearization fl(
      4, 2, [](const auto& x, auto f) { f = x.tail(2); },
      [](const auto& x, auto g) {
        g.setZero();
        g(0, 0) = 1.0 / (1.0 + x[0] * x[0]);
        g(1, 1) = 2.0;
        g(0, 1) = 0.1;
      });
  const Eigen::Vector4d x(0.3, -0.2, 0.1, 0.4);
  const Eigen::Vector2d v(1.0, -1.0);
  fl.update(x, v);  // warm-up: the first SVD may set up internal state
  double sink = 0.0;
  const std::uint64_t eigen_before = servoloop::test::eigen_assert_failures();
  AllocationGuard guard;
  {
    NoMalloc no_malloc;
    for (int i = 0; i < 3; ++i) {
      sink += rnea(model, data, q, qd, qdd)[0];
      sink += crba(model, data, q)(0, 0);
      sink += aba(model, data, q, qd, qdd)[0];
      sink += gravity(model, data, q)[0];
      sink += nonlinear_effects(model, data, q, qd)[0];
      sink += coriolis_matrix(model, data, q, qd)(0, 1);
      forward_kinematics(model, data, q);
      sink += frame_jacobian(model, data, q, 8, jac) ? jac(0, 0) : 0.0;
      sink += ct.update(q, qd, qdd, qd, qdd)[0];
      sink += pd.update(q, qd, qdd, qd)[0];
      sink += servoloop::control::feedforward(id, q, qd, qdd, u) ? u[0] : 0.0;
      adapter.update(states, setpoints, commands);
      drive_side.update(states, setpoints, commands);
      sink += commands[0].torque_nm;
      sink += fl.update(x, v)[0];
    }
  }
  EXPECT_EQ(guard.count(), 0u);
  EXPECT_EQ(servoloop::test::eigen_assert_failures(), eigen_before);
  EXPECT_EQ(fl.status(), LinearizationStatus::kOk);
  EXPECT_TRUE(std::isfinite(sink));
}

}  // namespace
