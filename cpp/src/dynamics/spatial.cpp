// Transforms and rigid-body inertias (Featherstone, "Rigid Body Dynamics Algorithms", ch. 2).
#include "servoloop/dynamics/spatial.hpp"

#include <Eigen/Geometry>

namespace servoloop::dynamics {
namespace {

Matrix3 skew(const Vector3& v) noexcept {
  Matrix3 s;
  s << 0.0, -v.z(), v.y(), v.z(), 0.0, -v.x(), -v.y(), v.x(), 0.0;
  return s;
}

}  // namespace

Transform Transform::from_xyz_rpy(const Vector3& xyz_m, const Vector3& rpy_rad) {
  Transform t;
  t.rotation = (Eigen::AngleAxisd(rpy_rad.z(), Vector3::UnitZ()) *
                Eigen::AngleAxisd(rpy_rad.y(), Vector3::UnitY()) *
                Eigen::AngleAxisd(rpy_rad.x(), Vector3::UnitX()))
                   .toRotationMatrix();
  t.translation = xyz_m;
  return t;
}

Transform Transform::operator*(const Transform& child) const noexcept {
  Transform t;
  t.rotation.noalias() = rotation * child.rotation;
  t.translation = act(child.translation);
  return t;
}

Eigen::Matrix4d Transform::matrix() const noexcept {
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  m.topLeftCorner<3, 3>() = rotation;
  m.topRightCorner<3, 1>() = translation;
  return m;
}

Inertia Inertia::from_com(double mass_kg, const Vector3& com_m, const Matrix3& inertia_com_kg_m2) {
  Inertia i;
  i.mass_kg = mass_kg;
  i.first_moment = mass_kg * com_m;
  // Parallel axis: I_origin = I_com - m [c]^2.
  const Matrix3 c = skew(com_m);
  i.rotational_origin = inertia_com_kg_m2 - mass_kg * c * c;
  return i;
}

Vector3 Inertia::com() const noexcept {
  return mass_kg > 0.0 ? Vector3(first_moment / mass_kg) : Vector3::Zero();
}

Matrix3 Inertia::rotational_com() const noexcept {
  const Matrix3 c = skew(com());
  return rotational_origin + mass_kg * c * c;
}

Vector6 Inertia::momentum(const Vector6& v) const noexcept {
  const auto lin = v.head<3>();
  const auto ang = v.tail<3>();
  Vector6 h;
  h.head<3>() = mass_kg * lin - first_moment.cross(ang);
  h.tail<3>() = first_moment.cross(lin) + rotational_origin * ang;
  return h;
}

Inertia Inertia::in_parent(const Transform& x) const noexcept {
  // Rotate into parent axes, then move the reference point from the child origin to the
  // parent origin: I' = I - m [p]^2 - [p][h] - [h][p], h' = h + m p, with [a][b] = b a^T - (a.b) 1
  // (rank-one terms instead of three skew products: CRBA calls this once per body).
  Inertia out;
  out.mass_kg = mass_kg;
  const Vector3 h = x.rotation * first_moment;
  const Vector3& p = x.translation;
  const Vector3 mp_plus_h = mass_kg * p + h;
  out.rotational_origin.noalias() = x.rotation * rotational_origin * x.rotation.transpose();
  out.rotational_origin.noalias() -= mp_plus_h * p.transpose() + p * h.transpose();
  out.rotational_origin.diagonal().array() += p.dot(mp_plus_h) + p.dot(h);
  out.first_moment = mp_plus_h;
  return out;
}

Matrix6 Inertia::matrix() const noexcept {
  Matrix6 m;
  const Matrix3 h = skew(first_moment);
  m.topLeftCorner<3, 3>() = mass_kg * Matrix3::Identity();
  m.topRightCorner<3, 3>() = -h;
  m.bottomLeftCorner<3, 3>() = h;
  m.bottomRightCorner<3, 3>() = rotational_origin;
  return m;
}

Inertia& Inertia::operator+=(const Inertia& other) noexcept {
  mass_kg += other.mass_kg;
  first_moment += other.first_moment;
  rotational_origin += other.rotational_origin;
  return *this;
}

}  // namespace servoloop::dynamics
