// ns per call of rnea, crba, aba and a computed-torque step (2- and 6-coordinate arms from
// tests/data/urdf), servoloop and -- when built with SERVOLOOP_BENCH_PINOCCHIO -- Pinocchio's
// C++ on the same URDF and states in the same run. Median over batches; run through
// tools/bench/bench_dynamics.py. Output: one line per case, "model algorithm library ns".
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <random>
#include <string>
#include <utility>
#include <vector>

#include "servoloop/dynamics/controllers.hpp"

#ifdef SERVOLOOP_BENCH_PINOCCHIO
#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/multibody.hpp>
#endif

namespace {

using namespace servoloop::dynamics;
using Vec = Eigen::VectorXd;
constexpr int kStates = 64;
constexpr int kBatches = 41;
constexpr int kCallsPerBatch = 4096;

double sink = 0.0;  // keeps the optimizer from dropping the calls

template <class Call>
double median_ns(Call&& call) {
  std::vector<double> ns;
  for (int b = 0; b < kBatches; ++b) {
    const auto t0 = std::chrono::steady_clock::now();
    for (int k = 0; k < kCallsPerBatch; ++k) sink += call(k % kStates);
    const auto t1 = std::chrono::steady_clock::now();
    ns.push_back(std::chrono::duration<double, std::nano>(t1 - t0).count() / kCallsPerBatch);
  }
  std::nth_element(ns.begin(), ns.begin() + kBatches / 2, ns.end());
  return ns[kBatches / 2];
}

struct States {
  std::vector<Vec> q, qd, qdd, tau;
};

void report(const std::string& model, const char* algo, const char* lib, double ns) {
  std::printf("%s %s %s %.1f\n", model.c_str(), algo, lib, ns);
}

void bench_ours(const std::string& name, const Model& m, const States& s) {
  Data d(m);
  const auto n = static_cast<Eigen::Index>(m.nv());
  ComputedTorque ct(m, Vec::Constant(n, 100.0), Vec::Constant(n, 20.0));
  report(name, "rnea", "servoloop", median_ns([&](int i) { return rnea(m, d, s.q[i], s.qd[i], s.qdd[i])[0]; }));
  report(name, "crba", "servoloop", median_ns([&](int i) { return crba(m, d, s.q[i])(0, 0); }));
  report(name, "aba", "servoloop", median_ns([&](int i) { return aba(m, d, s.q[i], s.qd[i], s.tau[i])[0]; }));
  report(name, "computed_torque", "servoloop", median_ns([&](int i) {
           return ct.update(s.q[i], s.qd[i], s.q[(i + 1) % kStates], s.qd[(i + 1) % kStates], s.qdd[i])[0];
         }));
}

#ifdef SERVOLOOP_BENCH_PINOCCHIO
/// The joint model Pinocchio's URDF parser would pick: axis-aligned types where it can.
pinocchio::JointIndex add_joint(pinocchio::Model& pm, pinocchio::JointIndex parent, const Body& b) {
  const pinocchio::SE3 placement(b.tree.rotation, b.tree.translation);
  const int aligned = b.axis.cwiseAbs().isApprox(Vector3::UnitX()) ? 0
                      : b.axis.cwiseAbs().isApprox(Vector3::UnitY()) ? 1
                      : b.axis.cwiseAbs().isApprox(Vector3::UnitZ()) ? 2 : -1;
  const bool positive = aligned >= 0 && b.axis[aligned] > 0;
  const std::string& name = b.joint_name;
  if (b.type == JointType::kPrismatic) {
    if (positive && aligned == 0) return pm.addJoint(parent, pinocchio::JointModelPX(), placement, name);
    if (positive && aligned == 1) return pm.addJoint(parent, pinocchio::JointModelPY(), placement, name);
    if (positive && aligned == 2) return pm.addJoint(parent, pinocchio::JointModelPZ(), placement, name);
    return pm.addJoint(parent, pinocchio::JointModelPrismaticUnaligned(b.axis), placement, name);
  }
  if (b.type == JointType::kContinuous) {
    if (positive && aligned == 0) return pm.addJoint(parent, pinocchio::JointModelRUBX(), placement, name);
    if (positive && aligned == 1) return pm.addJoint(parent, pinocchio::JointModelRUBY(), placement, name);
    if (positive && aligned == 2) return pm.addJoint(parent, pinocchio::JointModelRUBZ(), placement, name);
    return pm.addJoint(parent, pinocchio::JointModelRevoluteUnboundedUnaligned(b.axis), placement, name);
  }
  if (positive && aligned == 0) return pm.addJoint(parent, pinocchio::JointModelRX(), placement, name);
  if (positive && aligned == 1) return pm.addJoint(parent, pinocchio::JointModelRY(), placement, name);
  if (positive && aligned == 2) return pm.addJoint(parent, pinocchio::JointModelRZ(), placement, name);
  return pm.addJoint(parent, pinocchio::JointModelRevoluteUnaligned(b.axis), placement, name);
}

/// The same tree as Pinocchio's model (fixed links already merged into their bodies).
pinocchio::Model to_pinocchio(const Model& m) {
  pinocchio::Model pm;
  pm.gravity.linear(m.gravity());
  for (const Body& b : m.bodies()) {
    const auto parent = static_cast<pinocchio::JointIndex>(b.parent + 1);
    const pinocchio::JointIndex j = add_joint(pm, parent, b);
    pm.appendBodyToJoint(j, pinocchio::Inertia(b.inertia.mass_kg, b.inertia.com(), b.inertia.rotational_com()),
                         pinocchio::SE3::Identity());
  }
  return pm;
}

void bench_pinocchio(const std::string& name, const Model& m, const States& s) {
  const pinocchio::Model pm = to_pinocchio(m);
  pinocchio::Data pd(pm);
  // Our single angle of a continuous joint is Pinocchio's (cos, sin).
  std::vector<Vec> q;
  for (const Vec& ours : s.q) {
    Vec pq(pm.nq);
    for (std::size_t j = 1; j < pm.joints.size(); ++j) {
      const int iq = pm.joints[j].idx_q(), iv = pm.joints[j].idx_v();
      if (pm.joints[j].nq() == 2) {
        pq[iq] = std::cos(ours[iv]);
        pq[iq + 1] = std::sin(ours[iv]);
      } else {
        pq[iq] = ours[iv];
      }
    }
    q.push_back(pq);
  }
  // Same model, same numbers: the figures below compare like with like.
  Data d(m);
  double worst = 0.0;
  for (int i = 0; i < kStates; ++i) {
    worst = std::max(worst, (pinocchio::rnea(pm, pd, q[i], s.qd[i], s.qdd[i]) - rnea(m, d, s.q[i], s.qd[i], s.qdd[i]))
                                .cwiseAbs().maxCoeff());
  }
  std::fprintf(stderr, "%s: max |tau_pinocchio - tau_servoloop| = %.3g\n", name.c_str(), worst);
  const Vec kp = Vec::Constant(pm.nv, 100.0), kd = Vec::Constant(pm.nv, 20.0);
  Vec qdd_ref(pm.nv);
  report(name, "rnea", "pinocchio", median_ns([&](int i) { return pinocchio::rnea(pm, pd, q[i], s.qd[i], s.qdd[i])[0]; }));
  // Pinocchio 3 has two conventions (LOCAL, the default, and WORLD); each is reported.
  for (const auto& [convention, lib] : {std::pair{pinocchio::Convention::LOCAL, "pinocchio"},
                                        std::pair{pinocchio::Convention::WORLD, "pinocchio_world"}}) {
    // Pinocchio fills the upper triangle only; ours fills both, so the copy is counted.
    report(name, "crba", lib, median_ns([&, convention = convention](int i) {
             pinocchio::crba(pm, pd, q[i], convention);
             pd.M.triangularView<Eigen::StrictlyLower>() = pd.M.transpose().triangularView<Eigen::StrictlyLower>();
             return pd.M(0, 0);
           }));
    report(name, "aba", lib, median_ns([&, convention = convention](int i) {
             return pinocchio::aba(pm, pd, q[i], s.qd[i], s.tau[i], convention)[0];
           }));
  }
  report(name, "computed_torque", "pinocchio", median_ns([&](int i) {
           const int j = (i + 1) % kStates;
           qdd_ref = s.qdd[i] + kd.cwiseProduct(s.qd[j] - s.qd[i]) + kp.cwiseProduct(s.q[j] - s.q[i]);
           return pinocchio::rnea(pm, pd, q[i], s.qd[i], qdd_ref)[0];
         }));
}
#endif

}  // namespace

int main() {
  for (const char* file : {"planar2", "mixed6"}) {
    const std::string path = std::string(SERVOLOOP_URDF_DIR) + "/" + file + ".urdf";
    const Model m = Model::from_urdf_file(path);
    const auto n = static_cast<Eigen::Index>(m.nv());
    States s;
    std::mt19937 rng(42);
    std::uniform_real_distribution<double> u(-1.0, 1.0);
    auto random = [&](double scale) {
      Vec v(n);
      for (auto& x : v) x = scale * u(rng);
      return v;
    };
    Data d(m);
    for (int i = 0; i < kStates; ++i) {
      s.q.push_back(random(2.5));
      s.qd.push_back(random(3.0));
      s.qdd.push_back(random(10.0));
      s.tau.push_back(rnea(m, d, s.q.back(), s.qd.back(), s.qdd.back()));
    }
    const std::string name = std::string(file) + "(nv=" + std::to_string(n) + ")";
    bench_ours(name, m, s);
#ifdef SERVOLOOP_BENCH_PINOCCHIO
    bench_pinocchio(name, m, s);
#endif
  }
  std::fprintf(stderr, "checksum %g\n", sink);
  return 0;
}
