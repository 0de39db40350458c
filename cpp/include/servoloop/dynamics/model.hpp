#pragma once
// Rigid-body model of a fixed-base kinematic tree (serial chains are the common case): links
// joined by revolute, continuous, prismatic or fixed joints, built in code or parsed from URDF.
// Fixed joints merge their child link into the parent body and have no coordinate; every moving
// joint has exactly one coordinate (a continuous joint is one angle [rad], unlike Pinocchio's
// (cos, sin) pair). Immutable once built; the algorithms keep their scratch in a Data.
#include <cstddef>
#include <limits>
#include <string>
#include <string_view>
#include <vector>

#include "servoloop/dynamics/spatial.hpp"

namespace servoloop::dynamics {

enum class JointType { kRevolute, kContinuous, kPrismatic, kFixed };

/// URDF spelling of a joint type ("revolute", ...).
std::string_view to_string(JointType type) noexcept;

/// Limits as the URDF <limit> gives them; infinite when absent (continuous joints have no
/// position limits).
struct JointLimits {
  double lower = -std::numeric_limits<double>::infinity();    ///< [rad|m]
  double upper = std::numeric_limits<double>::infinity();     ///< [rad|m]
  double velocity = std::numeric_limits<double>::infinity();  ///< [rad/s|m/s]
  double effort = std::numeric_limits<double>::infinity();    ///< [N m|N]
};

/// The joint that attaches a link to its parent link.
struct JointSpec {
  std::string name;
  JointType type = JointType::kRevolute;
  Transform origin;                   ///< joint frame (= child link frame at q = 0) in the parent link frame
  Vector3 axis = Vector3::UnitX();    ///< in the joint frame; normalized when added (URDF default x)
  JointLimits limits;
};

/// Mass properties of a link as URDF <inertial> gives them (link frame).
struct InertialSpec {
  double mass_kg = 0.0;
  Vector3 com_m = Vector3::Zero();
  Matrix3 inertia_com_kg_m2 = Matrix3::Zero();  ///< about the centre of mass, link axes
};

/// One link and the joint to its parent.
struct LinkSpec {
  std::string name;
  std::string parent;  ///< name of an existing link
  JointSpec joint;
  InertialSpec inertial;
};

/// A moving joint and the (merged) rigid body it carries.
struct Body {
  std::string joint_name;
  JointType type = JointType::kRevolute;
  int parent = -1;           ///< parent body index, -1 for the fixed base
  Transform tree;            ///< joint frame in the parent body frame at q = 0
  Vector3 axis = Vector3::UnitX();
  /// k when axis is +e_k or -e_k (a coordinate axis of the joint frame), else -1: the algorithms
  /// then skip the general axis-angle formula and the zeros of the motion subspace.
  int axis_index = -1;
  JointLimits limits;
  Inertia inertia;           ///< this body and every link fixed to it, about the joint frame
};

/// A link: which body carries it and where.
struct Link {
  std::string name;
  int body = -1;             ///< body index, -1 when fixed to the base
  Transform placement;       ///< link frame in the body frame (in the base frame when body = -1)
};

class Model {
 public:
  /// An empty model whose base (fixed, world-aligned) is the link `root_link`.
  explicit Model(std::string root_link = "base_link");

  /// Parse URDF text. Throws ConfigError naming the link/joint and what was wrong.
  static Model from_urdf(std::string_view urdf_text);
  /// Parse a URDF file; errors also name the file.
  static Model from_urdf_file(const std::string& path);

  /// Add a link below an existing link. Throws ConfigError (duplicate/unknown names, a zero
  /// axis, non-finite numbers, negative mass, inertia not symmetric positive semi-definite).
  void add_link(const LinkSpec& link);

  /// Number of coordinates (= moving joints) [-].
  std::size_t nv() const noexcept { return bodies_.size(); }
  const std::vector<Body>& bodies() const noexcept { return bodies_; }
  const std::vector<Link>& links() const noexcept { return links_; }
  /// Names of the moving joints in coordinate order.
  std::vector<std::string> joint_names() const;
  /// Index of a link by name; throws ConfigError listing the links when unknown.
  std::size_t link_index(std::string_view name) const;

  /// Gravity acceleration in the base frame [m/s^2], default (0, 0, -9.81).
  const Vector3& gravity() const noexcept { return gravity_; }
  void set_gravity(const Vector3& gravity_m_s2);

 private:
  std::vector<Body> bodies_;
  std::vector<Link> links_;
  std::vector<std::string> joint_names_;  // every joint, fixed ones too (names are unique)
  Vector3 gravity_{0.0, 0.0, -9.81};
};

}  // namespace servoloop::dynamics
