#pragma once
// Inline spatial-vector operations of the recursive algorithms (six-vectors linear part first).
// X places a child frame in its parent: x_parent = R x_child + p.
#include <Eigen/Geometry>
#include <cmath>

#include "servoloop/dynamics/model.hpp"

namespace servoloop::dynamics::detail {

/// Motion of the parent frame expressed in the child frame.
inline Vector6 motion_to_child(const Transform& x, const Vector6& m) noexcept {
  Vector6 out;
  out.tail<3>().noalias() = x.rotation.transpose() * m.tail<3>();
  out.head<3>().noalias() = x.rotation.transpose() * (m.head<3>() - x.translation.cross(m.tail<3>()));
  return out;
}

/// Motion given in the child frame, expressed in the parent frame.
inline Vector6 motion_to_parent(const Transform& x, const Vector6& m) noexcept {
  Vector6 out;
  out.tail<3>().noalias() = x.rotation * m.tail<3>();
  out.head<3>() = x.rotation * m.head<3>() + x.translation.cross(out.tail<3>());
  return out;
}

/// Force given in the child frame, expressed in the parent frame.
inline Vector6 force_to_parent(const Transform& x, const Vector6& f) noexcept {
  Vector6 out;
  out.head<3>().noalias() = x.rotation * f.head<3>();
  out.tail<3>() = x.rotation * f.tail<3>() + x.translation.cross(out.head<3>());
  return out;
}

/// Motion cross product m1 x m2.
inline Vector6 cross_motion(const Vector6& m1, const Vector6& m2) noexcept {
  Vector6 out;
  out.head<3>() = m1.tail<3>().cross(m2.head<3>()) + m1.head<3>().cross(m2.tail<3>());
  out.tail<3>() = m1.tail<3>().cross(m2.tail<3>());
  return out;
}

/// Force cross product m x* f.
inline Vector6 cross_force(const Vector6& m, const Vector6& f) noexcept {
  Vector6 out;
  out.head<3>() = m.tail<3>().cross(f.head<3>());
  out.tail<3>() = m.tail<3>().cross(f.tail<3>()) + m.head<3>().cross(f.head<3>());
  return out;
}

/// 6x6 matrix of m x (motion cross product).
inline Matrix6 cross_matrix(const Vector6& m) noexcept {
  const auto skew = [](const Vector3& v) {
    Matrix3 s;
    s << 0.0, -v.z(), v.y(), v.z(), 0.0, -v.x(), -v.y(), v.x(), 0.0;
    return s;
  };
  Matrix6 out;
  const Matrix3 w = skew(m.tail<3>());
  out.topLeftCorner<3, 3>() = w;
  out.topRightCorner<3, 3>() = skew(m.head<3>());
  out.bottomLeftCorner<3, 3>().setZero();
  out.bottomRightCorner<3, 3>() = w;
  return out;
}

/// 6x6 matrix mapping parent motion to child motion (motion_to_child as a matrix).
inline Matrix6 motion_to_child_matrix(const Transform& x) noexcept {
  Matrix6 out;
  const Matrix3 rt = x.rotation.transpose();
  Matrix3 p;
  const Vector3& t = x.translation;
  p << 0.0, -t.z(), t.y(), t.z(), 0.0, -t.x(), -t.y(), t.x(), 0.0;
  out.topLeftCorner<3, 3>() = rt;
  out.topRightCorner<3, 3>().noalias() = -rt * p;
  out.bottomLeftCorner<3, 3>().setZero();
  out.bottomRightCorner<3, 3>() = rt;
  return out;
}

/// Motion subspace of a moving joint in its own frame (unit axis).
inline Vector6 subspace(const Body& b) noexcept {
  Vector6 s = Vector6::Zero();
  if (b.type == JointType::kPrismatic) {
    s.head<3>() = b.axis;
  } else {
    s.tail<3>() = b.axis;
  }
  return s;
}

/// S' f: the component of a force (or the generalized force) along the joint's subspace.
inline double subspace_dot(const Body& b, const Vector6& f) noexcept {
  const int offset = b.type == JointType::kPrismatic ? 0 : 3;
  if (b.axis_index >= 0) return b.axis[b.axis_index] * f[offset + b.axis_index];
  return b.axis.dot(f.segment<3>(offset));
}

/// I S: the momentum of a body moving at unit speed along the joint (Inertia::momentum(S)).
inline Vector6 momentum_along(const Inertia& inertia, const Body& b) noexcept {
  Vector6 h;
  if (b.type == JointType::kPrismatic) {
    h.head<3>() = inertia.mass_kg * b.axis;
    h.tail<3>() = inertia.first_moment.cross(b.axis);
  } else if (b.axis_index >= 0) {
    const double sign = b.axis[b.axis_index];
    h.head<3>() = -sign * inertia.first_moment.cross(Vector3::Unit(b.axis_index));
    h.tail<3>() = sign * inertia.rotational_origin.col(b.axis_index);
  } else {
    h.head<3>() = -inertia.first_moment.cross(b.axis);
    h.tail<3>().noalias() = inertia.rotational_origin * b.axis;
  }
  return h;
}

/// Placement of the body frame in its parent body frame at coordinate q.
inline Transform joint_placement(const Body& b, double q) noexcept {
  Transform x = b.tree;
  if (b.type == JointType::kPrismatic) {
    x.translation += b.tree.rotation * (b.axis * q);
  } else if (b.axis_index >= 0) {
    // Rotation by angle about +-e_k: columns a, b of the tree rotation turn in their plane.
    const int k = b.axis_index;
    const int ia = (k + 1) % 3;
    const int ib = (k + 2) % 3;
    const double angle = b.axis[k] * q;
    const double c = std::cos(angle);
    const double s = std::sin(angle);
    x.rotation.col(ia) = c * b.tree.rotation.col(ia) + s * b.tree.rotation.col(ib);
    x.rotation.col(ib) = c * b.tree.rotation.col(ib) - s * b.tree.rotation.col(ia);
  } else {
    x.rotation = b.tree.rotation * Eigen::AngleAxisd(q, b.axis).toRotationMatrix();
  }
  return x;
}

}  // namespace servoloop::dynamics::detail
