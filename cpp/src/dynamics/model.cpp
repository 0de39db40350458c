// Model construction: validation of every link/joint added, fixed-joint merging.
#include "servoloop/dynamics/model.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <string>
#include <utility>

#include "servoloop/core/error.hpp"

namespace servoloop::dynamics {
namespace {

[[noreturn]] void fail(const LinkSpec& link, const std::string& why) {
  throw ConfigError("dynamics model: link '" + link.name + "' (joint '" + link.joint.name +
                    "'): " + why);
}

bool finite(const auto& m) { return m.allFinite(); }

void check_inertial(const LinkSpec& link) {
  const InertialSpec& in = link.inertial;
  if (!(std::isfinite(in.mass_kg) && in.mass_kg >= 0.0)) {
    fail(link, "mass " + std::to_string(in.mass_kg) + " kg must be finite and >= 0");
  }
  if (!finite(in.com_m)) fail(link, "centre of mass must be finite");
  const Matrix3& i = in.inertia_com_kg_m2;
  if (!finite(i)) fail(link, "inertia must be finite");
  const double scale = std::max(1.0, i.cwiseAbs().maxCoeff());
  if (!(i - i.transpose()).isZero(1e-12 * scale)) fail(link, "inertia tensor is not symmetric");
  const Eigen::Vector3d principal = Eigen::SelfAdjointEigenSolver<Matrix3>(i).eigenvalues();
  if (principal.minCoeff() < -1e-12 * scale) {
    fail(link, "inertia tensor is not positive semi-definite (smallest principal moment " +
                   std::to_string(principal.minCoeff()) + " kg m^2; accepted: >= 0)");
  }
}

void check_joint(const LinkSpec& link) {
  const JointSpec& j = link.joint;
  if (j.name.empty()) fail(link, "the joint needs a name");
  if (!finite(j.origin.rotation) || !finite(j.origin.translation)) fail(link, "origin must be finite");
  const Matrix3& r = j.origin.rotation;
  if (!(r * r.transpose()).isIdentity(1e-9) || r.determinant() < 0.0) {
    fail(link, "origin rotation is not a rotation matrix");
  }
  if (j.type == JointType::kFixed) return;
  if (!finite(j.axis) || j.axis.norm() < 1e-12) fail(link, "axis must be a finite non-zero vector");
  const JointLimits& l = j.limits;
  if (std::isnan(l.lower) || std::isnan(l.upper) || std::isnan(l.velocity) || std::isnan(l.effort)) {
    fail(link, "limits must be numbers");
  }
  if (l.lower > l.upper) fail(link, "limit lower > upper");
  if (l.velocity < 0.0 || l.effort < 0.0) fail(link, "velocity and effort limits must be >= 0");
}

}  // namespace

std::string_view to_string(JointType type) noexcept {
  switch (type) {
    case JointType::kRevolute: return "revolute";
    case JointType::kContinuous: return "continuous";
    case JointType::kPrismatic: return "prismatic";
    case JointType::kFixed: return "fixed";
  }
  return "?";
}

Model::Model(std::string root_link) {
  if (root_link.empty()) throw ConfigError("dynamics model: the root link needs a name");
  links_.push_back(Link{std::move(root_link), -1, Transform{}});
}

void Model::add_link(const LinkSpec& link) {
  if (link.name.empty()) throw ConfigError("dynamics model: a link needs a name");
  for (const Link& l : links_) {
    if (l.name == link.name) fail(link, "a link of that name already exists");
  }
  for (const std::string& name : joint_names_) {
    if (name == link.joint.name) fail(link, "a joint of that name already exists");
  }
  const auto parent = std::find_if(links_.begin(), links_.end(),
                                   [&](const Link& l) { return l.name == link.parent; });
  if (parent == links_.end()) fail(link, "parent link '" + link.parent + "' does not exist (add it first)");
  check_joint(link);
  check_inertial(link);

  const InertialSpec& in = link.inertial;
  const Inertia inertia = Inertia::from_com(in.mass_kg, in.com_m, in.inertia_com_kg_m2);
  const int parent_body = parent->body;
  const Transform placement = parent->placement * link.joint.origin;
  joint_names_.push_back(link.joint.name);
  if (link.joint.type == JointType::kFixed) {
    // Welded: the link rides on the parent's body; its mass joins that body (or the base).
    if (parent_body >= 0) bodies_[static_cast<std::size_t>(parent_body)].inertia += inertia.in_parent(placement);
    links_.push_back(Link{link.name, parent_body, placement});
    return;
  }
  Body body;
  body.joint_name = link.joint.name;
  body.type = link.joint.type;
  body.parent = parent_body;
  body.tree = placement;
  body.axis = link.joint.axis.normalized();
  for (int k = 0; k < 3; ++k) {
    if (std::abs(body.axis[k]) == 1.0 && body.axis[(k + 1) % 3] == 0.0 && body.axis[(k + 2) % 3] == 0.0) {
      body.axis_index = k;
    }
  }
  body.limits = link.joint.limits;
  if (body.type == JointType::kContinuous) {
    body.limits.lower = -std::numeric_limits<double>::infinity();
    body.limits.upper = std::numeric_limits<double>::infinity();
  }
  body.inertia = inertia;
  bodies_.push_back(std::move(body));
  links_.push_back(Link{link.name, static_cast<int>(bodies_.size() - 1), Transform{}});
}

std::vector<std::string> Model::joint_names() const {
  std::vector<std::string> names;
  names.reserve(bodies_.size());
  for (const Body& b : bodies_) names.push_back(b.joint_name);
  return names;
}

std::size_t Model::link_index(std::string_view name) const {
  std::string known;
  for (std::size_t i = 0; i < links_.size(); ++i) {
    if (links_[i].name == name) return i;
    known += (i ? ", " : "") + links_[i].name;
  }
  throw ConfigError("dynamics model: no link '" + std::string(name) + "' (links: " + known + ")");
}

void Model::set_gravity(const Vector3& gravity_m_s2) {
  if (!gravity_m_s2.allFinite()) throw ConfigError("dynamics model: gravity must be finite");
  gravity_ = gravity_m_s2;
}

}  // namespace servoloop::dynamics
