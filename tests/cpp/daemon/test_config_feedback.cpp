// [joints.<name>.observer], state-feedback controllers (state_feedback, lqr, place) on a joint or
// a [groups.<name>], and what the validator says about them. The gains are checked against
// closed forms here and against python-control in tests/python/test_config_feedback.py.
#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <array>
#include <cmath>
#include <string>

#include "daemon/estimators.hpp"
#include "daemon/factories.hpp"
#include "servoloop/dynamics/algorithms.hpp"
#include "servoloop/dynamics/data.hpp"
#include "servoloop/dynamics/model.hpp"
#include "servoloop/core/error.hpp"
#include "servoloop/daemon/config.hpp"
#include "servoloop/lti/observers.hpp"
#include "alloc_counter.hpp"

namespace {

using servoloop::ConfigError;
using namespace servoloop::daemon;

constexpr std::string_view kTwoJoints = R"(
[buses.can0]
interface = "vcan0"
[joints.shoulder]
bus = "can0"
protocol = "mit"
node_id = 1
model = "AK80-6"
torque_limit = 5.0
[joints.elbow]
bus = "can0"
protocol = "mit"
node_id = 2
model = "AK80-6"
torque_limit = 3.0
)";

std::string with(std::string_view extra) { return std::string(kTwoJoints) + std::string(extra) + "\n"; }

std::string error_of(const std::string& text) {
  try {
    parse_config(text);
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "";
}

bool contains(const std::string& haystack, std::string_view needle) {
  return haystack.find(needle) != std::string::npos;
}

// A pid controller for the joint not under test.
constexpr std::string_view kElbowPid = "[joints.elbow.controller]\ntype = \"pid\"\nkp = 1\n";

}  // namespace

TEST(ConfigStateFeedback, LqrOfTheDoubleIntegratorIsTheClosedForm) {
  // A = [[0,1],[0,0]], B = [0;1], Q = I, R = 1: K = [1, sqrt(3)].
  const Config c = parse_config(with(std::string(kElbowPid) + R"(
[joints.shoulder.controller]
type = "lqr"
a = [[0, 1], [0, 0]]
b = [[0], [1]]
q = [1, 1]
r = [[1]]
)"));
  const Eigen::MatrixXd& k = c.joints[0].controller.state_feedback.gain;
  ASSERT_EQ(k.rows(), 1);
  ASSERT_EQ(k.cols(), 2);
  EXPECT_NEAR(k(0, 0), 1.0, 1e-12);
  EXPECT_NEAR(k(0, 1), std::sqrt(3.0), 1e-12);
  EXPECT_EQ(c.joints[0].controller.type, ControllerType::kLqr);
}

TEST(ConfigStateFeedback, PlacedPolesAreTheClosedLoopPoles) {
  // J = 0.01 kg m^2, b = 0.05 N m s/rad: poles -10 +- 10j give s^2 + 20 s + 200.
  const Config c = parse_config(with(std::string(kElbowPid) + R"(
[joints.shoulder.controller]
type = "place"
a = [[0, 1], [0, -5]]
b = [[0], [100]]
poles = [[-10, 10], [-10, -10]]
)"));
  const Eigen::MatrixXd& k = c.joints[0].controller.state_feedback.gain;
  Eigen::Matrix2d a{{0, 1}, {0, -5}};
  Eigen::Vector2d b{0, 100};
  const Eigen::Matrix2d closed = a - b * k;
  EXPECT_NEAR(-closed.trace(), 20.0, 1e-9);        // s^1 coefficient
  EXPECT_NEAR(closed.determinant(), 200.0, 1e-9);  // s^0 coefficient
}

TEST(ConfigStateFeedback, AGroupRunsItsJointsWithOneGainAndClampsEachTorque) {
  const Config c = parse_config(with(R"(
[groups.arm]
joints = ["elbow", "shoulder"]
[groups.arm.controller]
type = "state_feedback"
gain = [[10, 1, 2, 0.1], [0, 20, 0, 0.2]]
)"));
  ASSERT_EQ(c.groups.size(), 1u);
  EXPECT_EQ(c.groups[0].indices, (std::vector<std::size_t>{1, 0}));
  EXPECT_EQ(c.joints[0].group, "arm");
  EXPECT_EQ(c.joints[1].group, "arm");
  auto controller = make_group_controller(c.groups[0], c);
  ASSERT_EQ(controller->size(), 2u);
  // elbow (limit 3) is 0.1 rad short, shoulder (limit 5) 1 rad short: tau = K e, clamped.
  const std::array<servoloop::JointState, 2> states{};
  const std::array<servoloop::Setpoint, 2> setpoints{servoloop::Setpoint{0.1, 0, 0, 0.5},
                                                               servoloop::Setpoint{1.0, 0, 0, 0}};
  std::array<servoloop::JointCommand, 2> out{};
  servoloop::test::AllocationGuard guard;
  controller->update(states, setpoints, out);
  EXPECT_EQ(guard.count(), 0u);
  EXPECT_DOUBLE_EQ(out[0].torque_nm, 2.5);  // 10 * 0.1 + 1 * 1.0 + feedforward 0.5
  EXPECT_DOUBLE_EQ(out[1].torque_nm, 5.0);  // 20 * 1.0 = 20, clamped to the shoulder's 5
  EXPECT_EQ(out[0].kp_nm_per_rad, 0.0);
}

TEST(ConfigStateFeedback, ShapesDesignFailuresAndGroupMistakesAreReported) {
  const std::string shape = error_of(with(std::string(kElbowPid) +
                                          "[joints.shoulder.controller]\ntype = \"state_feedback\"\ngain = [[1, 2, 3]]"));
  EXPECT_TRUE(contains(shape, "joints.shoulder.controller.gain: expected an array of rows")) << shape;
  EXPECT_TRUE(contains(shape, "shape 1 x 2")) << shape;

  const std::string missing = error_of(with(std::string(kElbowPid) + "[joints.shoulder.controller]\ntype = \"lqr\"\na = [[0, 1], [0, 0]]"));
  EXPECT_TRUE(contains(missing, "joints.shoulder.controller.b: required for type \"lqr\"")) << missing;
  EXPECT_TRUE(contains(missing, "joints.shoulder.controller.q: required for type \"lqr\"")) << missing;

  // x1' = x1 (unstable) is not reached by the input: no stabilizing gain exists.
  const std::string design = error_of(with(std::string(kElbowPid) + R"(
[joints.shoulder.controller]
type = "lqr"
a = [[1, 0], [0, -1]]
b = [[0], [1]]
q = [1, 1]
r = [1]
)"));
  EXPECT_TRUE(contains(design, "joints.shoulder.controller.type: lqr design failed")) << design;
  EXPECT_TRUE(contains(design, "not stabilizable: the mode at 1")) << design;

  const std::string conj = error_of(with(std::string(kElbowPid) +
                                         "[joints.shoulder.controller]\ntype = \"place\"\na = [[0, 1], [0, 0]]\n"
                                         "b = [[0], [1]]\npoles = [[-1, 1], [-1, 2]]"));
  EXPECT_TRUE(contains(conj, "conjugate pairs")) << conj;

  const std::string groups = error_of(with(std::string(kElbowPid) + R"(
[joints.shoulder.controller]
type = "pid"
kp = 1
[groups.arm]
joints = ["shoulder", "elbw"]
[groups.arm.controller]
type = "pid"
kp = 1
)"));
  EXPECT_TRUE(contains(groups, "joints.shoulder.controller: joint is run by group \"arm\"")) << groups;
  EXPECT_TRUE(contains(groups, "no joint \"elbw\"; did you mean \"elbow\"?")) << groups;
  EXPECT_TRUE(contains(groups, "a group's controller is")) << groups;

  const std::string orphan = error_of(with(std::string(kElbowPid)));
  EXPECT_TRUE(contains(orphan, "joints.shoulder.controller: required key missing")) << orphan;
}

TEST(ConfigObserver, AlphaBetaGainsAreGivenTogetherAndStable) {
  const std::string pid = "[joints.shoulder.controller]\ntype = \"pid\"\nkp = 1\n" + std::string(kElbowPid);
  const std::string one = error_of(with(pid + "[joints.shoulder.observer]\ntype = \"alpha_beta\"\nalpha = 0.5"));
  EXPECT_TRUE(contains(one, "alpha and beta are given together")) << one;
  const std::string unstable =
      error_of(with(pid + "[joints.shoulder.observer]\ntype = \"alpha_beta\"\nalpha = 0.5\nbeta = 3.5"));
  EXPECT_TRUE(contains(unstable, "expected a number in 0 .. 2")) << unstable;
  const std::string jury =
      error_of(with(pid + "[joints.shoulder.observer]\ntype = \"alpha_beta\"\nalpha = 1.5\nbeta = 1.5"));
  EXPECT_TRUE(contains(jury, "unstable tracker")) << jury;
  const Config c = parse_config(with(pid + "[joints.shoulder.observer]\ntype = \"kalman\"\nalpha = 0.5"));
  ASSERT_TRUE(c.joints[0].observer.has_value());
  EXPECT_EQ(c.joints[0].observer->type, ObserverType::kKalman);
  ASSERT_EQ(c.warnings.size(), 1u);
  EXPECT_TRUE(contains(c.warnings[0], "alpha: has no effect for type \"kalman\"")) << c.warnings[0];
}

TEST(ConfigObserver, KalmanEstimatorConvergesToTheAlphaBetaGainsOfTheSameNoise) {
  // The steady state of the constant-velocity Kalman filter is Kalata's alpha-beta tracker.
  constexpr double kDt = 1e-3, kAccel = 50.0, kResolution = 1e-3;
  KalmanJointEstimator kf(kDt, kAccel, kResolution * kResolution / 12.0, 10.0);
  kf.reset(0.0);
  servoloop::test::AllocationGuard guard;
  for (int k = 0; k < 20000; ++k) kf.update(0.0);
  EXPECT_EQ(guard.count(), 0u);
  const auto ab = servoloop::lti::alpha_beta_gains(kDt, kAccel, kResolution);
  EXPECT_NEAR(kf.filter().K()(0, 0), ab.alpha, 1e-9);
  EXPECT_NEAR(kf.filter().K()(1, 0) * kDt, ab.beta, 1e-9);
}

TEST(ConfigObserver, EstimatorsTrackARampAndIgnoreNaN) {
  const std::string pid = "[joints.shoulder.controller]\ntype = \"pid\"\nkp = 1\n" + std::string(kElbowPid);
  for (const char* type : {"alpha_beta", "kalman"}) {
    SCOPED_TRACE(type);
    const Config c = parse_config(with(pid + "[joints.shoulder.observer]\ntype = \"" + type + "\"\naccel_std = 200"));
    const auto est = make_estimator(c.joints[0], *make_drive(c.joints[0]), 1000.0);
    ASSERT_NE(est, nullptr);
    est->reset(0.0);
    servoloop::test::AllocationGuard guard;
    for (int k = 1; k <= 2000; ++k) est->update(0.5 * k * 1e-3);  // 0.5 rad/s ramp
    est->update(std::nan(""));
    EXPECT_EQ(guard.count(), 0u);
    EXPECT_NEAR(est->velocity_rad_s(), 0.5, 1e-6);
    EXPECT_NEAR(est->position_rad(), 1.0005, 1e-6);  // the prediction one sample on
    EXPECT_TRUE(std::isfinite(est->position_rad()));
  }
  const Config plain = parse_config(with(pid));
  EXPECT_EQ(make_estimator(plain.joints[0], *make_drive(plain.joints[0]), 1000.0), nullptr);
}

TEST(ConfigDynamics, AComputedTorqueGroupLoadsItsUrdfAndCancelsGravity) {
  const std::string urdf = std::string(SERVOLOOP_TEST_DATA) + "/urdf/planar2.urdf";
  const Config c = parse_config(with(R"(
[groups.arm]
joints = ["shoulder", "elbow"]
[groups.arm.controller]
type = "computed_torque"
urdf = ")" + urdf + R"("
kp = [100, 100]
kd = [20, 20]
gravity = [0, -9.81, 0]
)"));
  ASSERT_EQ(c.groups.size(), 1u);
  EXPECT_EQ(c.groups[0].controller.type, ControllerType::kComputedTorque);
  auto controller = make_group_controller(c.groups[0], c);
  // At a setpoint equal to the state and at rest, computed torque is exactly gravity.
  std::array<servoloop::JointState, 2> states{};
  states[0].position_rad = 0.3;
  states[1].position_rad = -0.7;
  const std::array<servoloop::Setpoint, 2> setpoints{servoloop::Setpoint{0.3, 0, 0, 0},
                                                               servoloop::Setpoint{-0.7, 0, 0, 0}};
  std::array<servoloop::JointCommand, 2> out{};
  servoloop::test::AllocationGuard guard;
  controller->update(states, setpoints, out);
  EXPECT_EQ(guard.count(), 0u);
  auto model = servoloop::dynamics::Model::from_urdf_file(urdf);
  model.set_gravity({0.0, -9.81, 0.0});
  servoloop::dynamics::Data data(model);
  const Eigen::Vector2d q(0.3, -0.7);
  const Eigen::VectorXd g = servoloop::dynamics::gravity(model, data, q);
  EXPECT_NEAR(out[0].torque_nm, std::clamp(g(0), -5.0, 5.0), 1e-12);
  EXPECT_NEAR(out[1].torque_nm, std::clamp(g(1), -3.0, 3.0), 1e-12);
  EXPECT_NE(g(1), 0.0);
}

TEST(ConfigDynamics, JointsMustBeTheUrdfsMovingJointsInOrder) {
  const std::string urdf = std::string(SERVOLOOP_TEST_DATA) + "/urdf/planar2.urdf";
  const std::string order = error_of(with(R"(
[groups.arm]
joints = ["elbow", "shoulder"]
[groups.arm.controller]
type = "gravity_pd"
urdf = ")" + urdf + R"("
kp = [1, 1]
kd = [0.1, 0.1]
)"));
  EXPECT_TRUE(contains(order, "the URDF's moving joints are \"shoulder\", \"elbow\"")) << order;
  const std::string missing = error_of(with(std::string(kElbowPid) + R"(
[joints.shoulder.controller]
type = "gravity_pd"
urdf = "no/such.urdf"
kp = [1]
kd = [0.1, 0.2]
)"));
  EXPECT_TRUE(contains(missing, "joints.shoulder.controller.urdf:")) << missing;
  EXPECT_TRUE(contains(missing, "joints.shoulder.controller.kd: expected an array of numbers")) << missing;
  EXPECT_TRUE(contains(missing, "1 numbers")) << missing;
}
