// The daemon's estimators (cpp/src/daemon/estimators.hpp), from config text: each protocol's
// position resolution (Drive::position_resolution_rad), which estimator [joints.<name>.observer] builds with which gains, and the
// Kalman estimator converging on a quantized encoder.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <string>

#include "alloc_counter.hpp"
#include "daemon/estimators.hpp"
#include "daemon/factories.hpp"
#include "servoloop/core/error.hpp"
#include "servoloop/daemon/config.hpp"
#include "servoloop/drivers/mit_codec.hpp"
#include "servoloop/lti/observers.hpp"
#include "servoloop/rt/joint_estimator.hpp"

namespace {

using namespace servoloop;
using namespace servoloop::daemon;
using AlphaBetaEstimator = rt::FilterEstimator<lti::AlphaBetaFilter>;

Config one_joint(const std::string& protocol, const std::string& joint_keys, const std::string& tables = "") {
  return parse_config("[buses.can0]\ninterface = \"vcan0\"\n[joints.j]\nbus = \"can0\"\nprotocol = \"" + protocol +
                      "\"\nnode_id = 1\ntorque_limit = 5.0\nvelocity_limit = 12.0\n" + joint_keys +
                      "[joints.j.controller]\ntype = \"pid\"\nkp = 1\n" + tables);
}

constexpr double kTwoPi = 2.0 * std::numbers::pi;

// The estimators take the measurement's quantization from the joint's drive.
double position_resolution(const JointConfig& joint) { return make_drive(joint)->position_resolution_rad(); }

std::unique_ptr<rt::JointEstimator> make_estimator(const JointConfig& joint, double rate_hz) {
  return daemon::make_estimator(joint, *make_drive(joint), rate_hz);
}

// --- position_resolution ----------------------------------------------------------------------

TEST(Estimators, MitPositionResolutionIsItsModelsRangeOver16Bits) {
  for (const char* model : {"AK80-6", "AK10-9", "AK80-64"}) {
    SCOPED_TRACE(model);
    const auto lim = drivers::mit::model_limits(model);
    ASSERT_TRUE(lim.has_value());
    EXPECT_DOUBLE_EQ(position_resolution(one_joint("mit", "model = \"" + std::string(model) + "\"\n").joints[0]),
                     (lim->p_max - lim->p_min) / 65535.0);
  }
  EXPECT_DOUBLE_EQ(position_resolution(one_joint("mit", "model = \"AK80-6\"\n").joints[0]), 25.0 / 65535.0);
  // A model the codec does not know is refused when the file is read (the protocol table knows the models).
  EXPECT_THROW(one_joint("mit", "model = \"AK99-1\"\n"), ConfigError);
}

TEST(Estimators, OdrivePositionResolutionAssumesA14BitEncoderBehindTheGear) {
  EXPECT_DOUBLE_EQ(position_resolution(one_joint("odrive", "").joints[0]), kTwoPi / 16384.0);
  EXPECT_DOUBLE_EQ(position_resolution(one_joint("odrive", "", "[joints.j.drive]\ngear_ratio = 8.0\n").joints[0]),
                   kTwoPi / 16384.0 / 8.0);
}

TEST(Estimators, Cia402PositionResolutionIsOneIncrementAtTheJoint) {
  EXPECT_DOUBLE_EQ(position_resolution(one_joint("cia402", "").joints[0]), kTwoPi / 65536.0);
  EXPECT_DOUBLE_EQ(
      position_resolution(
          one_joint("cia402", "", "[joints.j.drive]\nincrements_per_rev = 4096\ngear_ratio = 3.0\n").joints[0]),
      kTwoPi / 4096.0 / 3.0);
}

// --- make_estimator ---------------------------------------------------------------------------

TEST(Estimators, NoObserverTableNoEstimator) {
  EXPECT_EQ(make_estimator(one_joint("mit", "model = \"AK80-6\"\n").joints[0], 1000.0), nullptr);
}

TEST(Estimators, AlphaBetaWithGivenGainsUsesThemAtTheLoopsPeriod) {
  const Config c = one_joint("mit", "model = \"AK80-6\"\n", "[joints.j.observer]\ntype = \"alpha_beta\"\nalpha = 0.5\nbeta = 0.1\n");
  const auto est = make_estimator(c.joints[0], 250.0);
  const auto* ab = dynamic_cast<const AlphaBetaEstimator*>(est.get());
  ASSERT_NE(ab, nullptr);
  const lti::AlphaBetaParams& p = ab->filter().params();
  EXPECT_EQ(p.dt_s, 1.0 / 250.0);
  EXPECT_EQ(p.alpha, 0.5);
  EXPECT_EQ(p.beta, 0.1);
  EXPECT_EQ(p.gamma, 0.0);
  // One sample from rest at 0: x = alpha z, v = beta z / dt.
  est->reset(0.0);
  est->update(0.01);
  EXPECT_NEAR(est->position_rad(), 0.5 * 0.01, 1e-15);
  EXPECT_NEAR(est->velocity_rad_s(), 0.1 * 0.01 * 250.0, 1e-12);
}

TEST(Estimators, AlphaBetaWithoutGainsDerivesThemFromTheNoiseAndTheResolution) {
  // resolution given
  const Config given = one_joint("cia402", "",
                                 "[joints.j.observer]\ntype = \"alpha_beta\"\naccel_std = 50.0\nresolution = 1e-3\n");
  const auto a = make_estimator(given.joints[0], 1000.0);
  const auto* fa = dynamic_cast<const AlphaBetaEstimator*>(a.get());
  ASSERT_NE(fa, nullptr);
  const lti::AlphaBetaParams want = lti::alpha_beta_gains(1e-3, 50.0, 1e-3);
  EXPECT_DOUBLE_EQ(fa->filter().params().alpha, want.alpha);
  EXPECT_DOUBLE_EQ(fa->filter().params().beta, want.beta);
  // resolution 0 (the default): the protocol's, here 4096 increments per turn, gear 2.
  const Config derived = one_joint("cia402", "",
                                   "[joints.j.drive]\nincrements_per_rev = 4096\ngear_ratio = 2.0\n"
                                   "[joints.j.observer]\ntype = \"alpha_beta\"\naccel_std = 50.0\n");
  const auto b = make_estimator(derived.joints[0], 1000.0);
  const auto* fb = dynamic_cast<const AlphaBetaEstimator*>(b.get());
  ASSERT_NE(fb, nullptr);
  const lti::AlphaBetaParams from_drive = lti::alpha_beta_gains(1e-3, 50.0, kTwoPi / 4096.0 / 2.0);
  EXPECT_DOUBLE_EQ(fb->filter().params().alpha, from_drive.alpha);
  EXPECT_DOUBLE_EQ(fb->filter().params().beta, from_drive.beta);
  EXPECT_NE(from_drive.alpha, want.alpha) << "the two resolutions give different gains";
  // More acceleration noise allowed: faster (larger) gains.
  const Config agile = one_joint("cia402", "",
                                 "[joints.j.observer]\ntype = \"alpha_beta\"\naccel_std = 500.0\nresolution = 1e-3\n");
  const auto c = make_estimator(agile.joints[0], 1000.0);
  EXPECT_GT(dynamic_cast<const AlphaBetaEstimator&>(*c).filter().params().alpha, want.alpha);
}

TEST(Estimators, KalmanStartsFromThePriorAndConvergesToTheAlphaBetaGainsOfTheSameNoise) {
  const Config c = one_joint("odrive", "", "[joints.j.observer]\ntype = \"kalman\"\naccel_std = 80.0\n");
  const auto est = make_estimator(c.joints[0], 1000.0);
  auto* kf = dynamic_cast<KalmanJointEstimator*>(est.get());
  ASSERT_NE(kf, nullptr);
  const double q = kTwoPi / 16384.0;  // the ODrive's assumed resolution
  est->reset(0.2);
  EXPECT_EQ(est->position_rad(), 0.2);
  EXPECT_EQ(est->velocity_rad_s(), 0.0);
  // Prior: the position known to the quantization noise, the velocity to velocity_limit.
  EXPECT_DOUBLE_EQ(kf->filter().P()(0, 0), q * q / 12.0);
  EXPECT_DOUBLE_EQ(kf->filter().P()(1, 1), 12.0 * 12.0);
  EXPECT_EQ(kf->filter().P()(0, 1), 0.0);
  for (int k = 0; k < 20000; ++k) est->update(0.2);
  const lti::AlphaBetaParams ab = lti::alpha_beta_gains(1e-3, 80.0, q);
  EXPECT_NEAR(kf->filter().K()(0, 0), ab.alpha, 1e-9);
  EXPECT_NEAR(kf->filter().K()(1, 0) * 1e-3, ab.beta, 1e-9);
  // reset() restarts from the prior, not from the converged covariance.
  est->reset(0.0);
  EXPECT_DOUBLE_EQ(kf->filter().P()(1, 1), 144.0);
}

TEST(Estimators, KalmanTracksAQuantizedRampFromAWrongInitialVelocityWithoutAllocating) {
  // An MIT AK80-6 encoder (0.38 mrad steps) on a joint turning at 1.5 rad/s; the estimator starts at rest.
  const Config c = one_joint("mit", "model = \"AK80-6\"\n", "[joints.j.observer]\ntype = \"kalman\"\naccel_std = 100.0\n");
  const auto est = make_estimator(c.joints[0], 1000.0);
  ASSERT_NE(dynamic_cast<KalmanJointEstimator*>(est.get()), nullptr);
  const double q = position_resolution(c.joints[0]);
  auto encoder = [q](double x) { return std::round(x / q) * q; };
  est->reset(0.0);
  servoloop::test::AllocationGuard guard;
  double worst_late = 0.0, mean_late = 0.0;
  for (int k = 1; k <= 3000; ++k) {
    const double x = 1.5 * k * 1e-3;
    est->update(encoder(x));
    if (k > 100) {  // after 0.1 s: the gain from the wide velocity prior has pulled it in
      worst_late = std::max(worst_late, std::fabs(est->velocity_rad_s() - 1.5));
      mean_late += est->velocity_rad_s() / 2900.0;
    }
    if (k == 3000) {
      EXPECT_NEAR(est->position_rad(), x, 2.0 * q);
    }
  }
  EXPECT_EQ(guard.count(), 0u);
  // The encoder steps 3.9 LSB per sample: the estimate beats around 1.5 rad/s, unbiased.
  EXPECT_LT(worst_late, 0.25) << "started 1.5 rad/s off";
  EXPECT_NEAR(mean_late, 1.5, 0.005);
  // A NaN sample is rejected: counted, and the estimate keeps the prediction.
  auto* kf = dynamic_cast<KalmanJointEstimator*>(est.get());
  const double v = est->velocity_rad_s();
  est->update(std::nan(""));
  EXPECT_EQ(kf->filter().rejected(), 1u);
  EXPECT_NEAR(est->velocity_rad_s(), v, 1e-12);
  EXPECT_TRUE(std::isfinite(est->position_rad()));
}

}  // namespace
