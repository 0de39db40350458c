// The Christoffel-consistent Coriolis matrix, O(n) spatial work + O(n^2) dot products.
//
// With the generalized momentum p = M(q) qd and N = dp/dq at fixed qd, the Christoffel symbols
// give C = (dM/dt + N - N^T) / 2: then C qd = dM/dt qd - dT/dq and dM/dt - 2C = N^T - N is skew.
// In world frame, with S_j the joint axes, v_j body velocities, I_j body inertias, Ic_j / hc_j
// the inertia / momentum of the subtree of j, and a_j = dS_j/dt = v_j x S_j:
//   dM/dt_kj = a_k . Ic_j S_j + S_k . (dIc_j/dt S_j + Ic_j a_j)      (k ancestor-or-self of j)
//   N_jk     = S_j . Ic_j a_k                                         (k ancestor-or-self of j)
//   N_kj     = S_k . (S_j x* hc_j + Ic_j a_j)                         (k strict ancestor of j)
// and every other entry is zero (joints on different branches do not interact).
#include "servoloop/dynamics/algorithms.hpp"
#include "spatial_ops.hpp"

namespace servoloop::dynamics {
namespace {

std::size_t idx(int i) noexcept { return static_cast<std::size_t>(i); }
Eigen::Index col(std::size_t i) noexcept { return static_cast<Eigen::Index>(i); }

/// World-frame axes, velocities and subtree inertias/momenta/inertia rates into data.
void world_quantities(const Model& model, Data& data, const VecRef& qd) noexcept {
  const auto& bodies = model.bodies();
  const std::size_t n = bodies.size();
  for (std::size_t i = 0; i < n; ++i) {
    const Body& b = bodies[i];
    const Transform& x = data.world_to_body[i];
    const Vector6 s = detail::motion_to_parent(x, detail::subspace(b));
    data.s_world.col(col(i)) = s;
    data.v_world[i] = s * qd[col(i)];
    if (b.parent >= 0) data.v_world[i] += data.v_world[idx(b.parent)];
    data.s_dot.col(col(i)) = detail::cross_motion(data.v_world[i], s);
    const Matrix6 inertia = b.inertia.in_parent(x).matrix();
    const Matrix6 vx = detail::cross_matrix(data.v_world[i]);
    data.i_composite[i] = inertia;
    data.h_composite[i].noalias() = inertia * data.v_world[i];
    // d/dt of an inertia carried with velocity v: v x* I - I v x, with v x* = -(v x)^T.
    data.i_dot_composite[i].noalias() = -vx.transpose() * inertia;
    data.i_dot_composite[i].noalias() -= inertia * vx;
  }
  for (std::size_t i = n; i-- > 0;) {
    const int p = bodies[i].parent;
    if (p < 0) continue;
    data.i_composite[idx(p)] += data.i_composite[i];
    data.i_dot_composite[idx(p)] += data.i_dot_composite[i];
    data.h_composite[idx(p)] += data.h_composite[i];
  }
}

}  // namespace

const Eigen::MatrixXd& coriolis_matrix(const Model& model, Data& data, const VecRef& q,
                                       const VecRef& qd) noexcept {
  const auto n = static_cast<Eigen::Index>(model.nv());
  if (q.size() != n || qd.size() != n) {
    data.coriolis.setConstant(std::numeric_limits<double>::quiet_NaN());
    return data.coriolis;
  }
  forward_kinematics(model, data, q);
  world_quantities(model, data, qd);
  const auto& bodies = model.bodies();
  for (std::size_t j = 0; j < bodies.size(); ++j) {
    const Eigen::Index cj = col(j);
    const Vector6 s = data.s_world.col(cj);
    const Vector6 a = data.s_dot.col(cj);
    const Matrix6& ic = data.i_composite[j];
    data.b.col(cj).noalias() = ic * s;
    data.d.col(cj).noalias() = data.i_dot_composite[j] * s + ic * a;
    data.e.col(cj) = detail::cross_force(s, data.h_composite[j]) + ic * a;
  }
  data.m_dot.setZero();
  data.momentum_jacobian.setZero();
  for (std::size_t j = 0; j < bodies.size(); ++j) {
    const Eigen::Index cj = col(j);
    for (int k = static_cast<int>(j); k >= 0; k = bodies[idx(k)].parent) {
      const Eigen::Index ck = k;
      const double m_dot = data.s_dot.col(ck).dot(data.b.col(cj)) + data.s_world.col(ck).dot(data.d.col(cj));
      data.m_dot(ck, cj) = m_dot;
      data.m_dot(cj, ck) = m_dot;
      data.momentum_jacobian(cj, ck) = data.b.col(cj).dot(data.s_dot.col(ck));
      if (ck != cj) data.momentum_jacobian(ck, cj) = data.s_world.col(ck).dot(data.e.col(cj));
    }
  }
  data.coriolis = 0.5 * (data.m_dot + data.momentum_jacobian - data.momentum_jacobian.transpose());
  return data.coriolis;
}

}  // namespace servoloop::dynamics
