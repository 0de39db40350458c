// RNEA, CRBA, ABA (Featherstone, "Rigid Body Dynamics Algorithms", ch. 5-7) in body-local
// frames, and the Christoffel-consistent Coriolis matrix in world frame (see coriolis_matrix).
#include "servoloop/dynamics/algorithms.hpp"

#include <limits>

#include "spatial_ops.hpp"

namespace servoloop::dynamics {
namespace {

using detail::cross_force;
using detail::cross_motion;
using detail::force_to_parent;
using detail::motion_to_child;
using detail::motion_to_parent;
using detail::subspace;

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

std::size_t idx(int i) noexcept { return static_cast<std::size_t>(i); }
Eigen::Index col(std::size_t i) noexcept { return static_cast<Eigen::Index>(i); }

bool sized(const Model& model, const VecRef& v) noexcept {
  return v.size() == static_cast<Eigen::Index>(model.nv());
}

/// The base accelerates upward at -g: gravity then enters every body through its acceleration.
Vector6 base_acceleration(const Model& model) noexcept {
  Vector6 a = Vector6::Zero();
  a.head<3>() = -model.gravity();
  return a;
}

void local_placements(const Model& model, Data& data, const VecRef& q) noexcept {
  const auto& bodies = model.bodies();
  for (std::size_t i = 0; i < bodies.size(); ++i) data.parent_to_body[i] = detail::joint_placement(bodies[i], q[col(i)]);
}

void placements(const Model& model, Data& data, const VecRef& q) noexcept {
  local_placements(model, data, q);
  const auto& bodies = model.bodies();
  for (std::size_t i = 0; i < bodies.size(); ++i) {
    const int p = bodies[i].parent;
    data.world_to_body[i] = p < 0 ? data.parent_to_body[i] : data.world_to_body[idx(p)] * data.parent_to_body[i];
  }
}

}  // namespace

const Eigen::VectorXd& rnea(const Model& model, Data& data, const VecRef& q, const VecRef& qd,
                            const VecRef& qdd) noexcept {
  if (!sized(model, q) || !sized(model, qd) || !sized(model, qdd)) {
    data.tau.setConstant(kNaN);
    return data.tau;
  }
  placements(model, data, q);
  const auto& bodies = model.bodies();
  const std::size_t n = bodies.size();
  const Vector6 a0 = base_acceleration(model);
  for (std::size_t i = 0; i < n; ++i) {
    const Body& b = bodies[i];
    const Vector6 s = subspace(b);
    const Transform& x = data.parent_to_body[i];
    const Vector6 vj = s * qd[col(i)];
    if (b.parent < 0) {
      data.v[i] = vj;
      data.a[i] = motion_to_child(x, a0) + s * qdd[col(i)];
    } else {
      data.v[i] = motion_to_child(x, data.v[idx(b.parent)]) + vj;
      data.a[i] = motion_to_child(x, data.a[idx(b.parent)]) + s * qdd[col(i)] + cross_motion(data.v[i], vj);
    }
    data.f[i] = b.inertia.momentum(data.a[i]) + cross_force(data.v[i], b.inertia.momentum(data.v[i]));
  }
  for (std::size_t i = n; i-- > 0;) {
    const Body& b = bodies[i];
    data.tau[col(i)] = detail::subspace_dot(b, data.f[i]);
    if (b.parent >= 0) data.f[idx(b.parent)] += force_to_parent(data.parent_to_body[i], data.f[i]);
  }
  return data.tau;
}

const Eigen::VectorXd& gravity(const Model& model, Data& data, const VecRef& q) noexcept {
  return rnea(model, data, q, data.zero, data.zero);
}

const Eigen::VectorXd& nonlinear_effects(const Model& model, Data& data, const VecRef& q,
                                         const VecRef& qd) noexcept {
  return rnea(model, data, q, qd, data.zero);
}

const Eigen::MatrixXd& crba(const Model& model, Data& data, const VecRef& q) noexcept {
  if (!sized(model, q)) {
    data.mass.setConstant(kNaN);
    return data.mass;
  }
  // Backward over the bodies (a parent's index is below its children's): when body i is reached,
  // its composite inertia is complete. Only the local placements are needed, no world frames.
  local_placements(model, data, q);
  const auto& bodies = model.bodies();
  const std::size_t n = bodies.size();
  for (std::size_t i = 0; i < n; ++i) data.composite[i] = bodies[i].inertia;
  data.mass.setZero();
  for (std::size_t i = n; i-- > 0;) {
    // Column i: the force the composite body i needs for unit qdd_i, carried to the root.
    Vector6 force = detail::momentum_along(data.composite[i], bodies[i]);
    data.mass(col(i), col(i)) = detail::subspace_dot(bodies[i], force);
    for (std::size_t j = i; bodies[j].parent >= 0;) {
      force = force_to_parent(data.parent_to_body[j], force);
      j = idx(bodies[j].parent);
      const double m = detail::subspace_dot(bodies[j], force);
      data.mass(col(i), col(j)) = m;
      data.mass(col(j), col(i)) = m;
    }
    const int p = bodies[i].parent;
    if (p >= 0) data.composite[idx(p)] += data.composite[i].in_parent(data.parent_to_body[i]);
  }
  return data.mass;
}

const Eigen::VectorXd& aba(const Model& model, Data& data, const VecRef& q, const VecRef& qd,
                           const VecRef& tau) noexcept {
  if (!sized(model, q) || !sized(model, qd) || !sized(model, tau)) {
    data.qdd.setConstant(kNaN);
    return data.qdd;
  }
  placements(model, data, q);
  const auto& bodies = model.bodies();
  const std::size_t n = bodies.size();
  for (std::size_t i = 0; i < n; ++i) {
    const Body& b = bodies[i];
    const Vector6 vj = subspace(b) * qd[col(i)];
    const Transform& x = data.parent_to_body[i];
    data.v[i] = b.parent < 0 ? vj : Vector6(motion_to_child(x, data.v[idx(b.parent)]) + vj);
    data.c[i] = cross_motion(data.v[i], vj);
    data.articulated[i] = b.inertia.matrix();
    data.p_a[i] = cross_force(data.v[i], b.inertia.momentum(data.v[i]));
  }
  for (std::size_t i = n; i-- > 0;) {
    const Body& b = bodies[i];
    const Vector6 s = subspace(b);
    data.u_vec[i].noalias() = data.articulated[i] * s;
    data.d_inv[i] = 1.0 / detail::subspace_dot(b, data.u_vec[i]);
    data.u[i] = tau[col(i)] - detail::subspace_dot(b, data.p_a[i]);
    if (b.parent < 0) continue;
    const Matrix6 ia = data.articulated[i] - data.u_vec[i] * data.u_vec[i].transpose() * data.d_inv[i];
    const Vector6 pa = data.p_a[i] + ia * data.c[i] + data.u_vec[i] * (data.u[i] * data.d_inv[i]);
    const Matrix6 xm = detail::motion_to_child_matrix(data.parent_to_body[i]);
    data.articulated[idx(b.parent)].noalias() += xm.transpose() * ia * xm;
    data.p_a[idx(b.parent)] += force_to_parent(data.parent_to_body[i], pa);
  }
  const Vector6 a0 = base_acceleration(model);
  for (std::size_t i = 0; i < n; ++i) {
    const Body& b = bodies[i];
    const Vector6& a_parent = b.parent < 0 ? a0 : data.a[idx(b.parent)];
    const Vector6 a = motion_to_child(data.parent_to_body[i], a_parent) + data.c[i];
    const double qdd = (data.u[i] - data.u_vec[i].dot(a)) * data.d_inv[i];
    data.qdd[col(i)] = qdd;
    data.a[i] = a + subspace(b) * qdd;
  }
  return data.qdd;
}

void forward_kinematics(const Model& model, Data& data, const VecRef& q) noexcept {
  const auto& links = model.links();
  if (!sized(model, q)) {
    Transform nan;
    nan.rotation.setConstant(kNaN);
    nan.translation.setConstant(kNaN);
    for (auto& l : data.link_placements) l = nan;
    return;
  }
  placements(model, data, q);
  for (std::size_t l = 0; l < links.size(); ++l) {
    const int b = links[l].body;
    data.link_placements[l] = b < 0 ? links[l].placement : data.world_to_body[idx(b)] * links[l].placement;
  }
}

bool frame_jacobian(const Model& model, Data& data, const VecRef& q, std::size_t link,
                    Eigen::Ref<Matrix6X> jacobian) noexcept {
  const auto n = static_cast<Eigen::Index>(model.nv());
  if (link >= model.links().size() || jacobian.cols() != n || !sized(model, q)) return false;
  forward_kinematics(model, data, q);
  jacobian.setZero();
  const Vector3& point = data.link_placements[link].translation;
  for (int j = model.links()[link].body; j >= 0; j = model.bodies()[idx(j)].parent) {
    // Column j: velocity of the link origin and angular velocity, world axes, per unit qd_j.
    const Transform& x = data.world_to_body[idx(j)];
    const Vector6 s = motion_to_parent(x, subspace(model.bodies()[idx(j)]));
    jacobian.col(j).head<3>() = s.head<3>() + s.tail<3>().cross(point);
    jacobian.col(j).tail<3>() = s.tail<3>();
  }
  return true;
}

}  // namespace servoloop::dynamics
