#pragma once
// Spatial algebra types shared by the model and the algorithms. Six-vectors follow Pinocchio's
// layout, linear part first: a motion is [v (m/s); w (rad/s)] at a frame's origin, a force is
// [f (N); n (N m)] about that origin, both in that frame's axes.
#include <Eigen/Core>

namespace servoloop::dynamics {

using Vector3 = Eigen::Vector3d;
using Matrix3 = Eigen::Matrix3d;
using Vector6 = Eigen::Matrix<double, 6, 1>;
using Matrix6 = Eigen::Matrix<double, 6, 6>;
using Matrix6X = Eigen::Matrix<double, 6, Eigen::Dynamic>;

/// Rigid placement of a child frame in a parent frame: x_parent = rotation * x_child + translation.
struct Transform {
  Matrix3 rotation = Matrix3::Identity();
  Vector3 translation = Vector3::Zero();  ///< [m]

  /// URDF <origin xyz rpy>: translation [m], then fixed-axis roll-pitch-yaw [rad] (R = Rz Ry Rx).
  static Transform from_xyz_rpy(const Vector3& xyz_m, const Vector3& rpy_rad);
  /// Composition: (this * child) places child's child frame in this frame's parent.
  Transform operator*(const Transform& child) const noexcept;
  /// A point given in the child frame, expressed in the parent frame [m].
  Vector3 act(const Vector3& point_m) const noexcept { return rotation * point_m + translation; }
  /// 4x4 homogeneous matrix.
  Eigen::Matrix4d matrix() const noexcept;
};

/// Rigid-body inertia about a frame's origin, in that frame: mass, first moment h = m c and the
/// rotational inertia about the origin (not the centre of mass).
struct Inertia {
  double mass_kg = 0.0;
  Vector3 first_moment = Vector3::Zero();          ///< m * com [kg m]
  Matrix3 rotational_origin = Matrix3::Zero();      ///< about the frame origin [kg m^2]

  /// URDF <inertial>: mass [kg], centre of mass [m] and inertia about it [kg m^2], link frame.
  static Inertia from_com(double mass_kg, const Vector3& com_m, const Matrix3& inertia_com_kg_m2);
  /// Centre of mass [m] (zero for a massless body).
  Vector3 com() const noexcept;
  /// Rotational inertia about the centre of mass [kg m^2].
  Matrix3 rotational_com() const noexcept;
  /// Momentum [N s; N m s] of a body moving with motion v.
  Vector6 momentum(const Vector6& v) const noexcept;
  /// The same body seen from the parent frame of `x` (x places this frame in the parent).
  Inertia in_parent(const Transform& x) const noexcept;
  /// 6x6 spatial inertia (linear rows first).
  Matrix6 matrix() const noexcept;
  Inertia& operator+=(const Inertia& other) noexcept;
};

}  // namespace servoloop::dynamics
