// URDF (http://wiki.ros.org/urdf/XML) to Model with tinyxml2. Supported: <link> with optional
// <inertial>, <joint> of type revolute, continuous, prismatic, fixed. Visual, collision,
// transmission and gazebo elements are ignored; anything that changes the dynamics and is not
// supported (floating/planar joints, mimic, loops) is an error naming the element.
#include <tinyxml2.h>

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <map>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "servoloop/core/error.hpp"
#include "servoloop/dynamics/model.hpp"

namespace servoloop::dynamics {
namespace {

using tinyxml2::XMLElement;

[[noreturn]] void fail(const std::string& where, const std::string& why) {
  throw ConfigError("URDF: " + where + ": " + why);
}

std::string name_of(const XMLElement& e, const char* kind) {
  const char* name = e.Attribute("name");
  if (name == nullptr || *name == '\0') {
    fail(std::string("<") + kind + "> at line " + std::to_string(e.GetLineNum()), "has no name attribute");
  }
  return name;
}

/// Whitespace-separated numbers of an attribute; `fallback` when the attribute is absent.
std::vector<double> numbers(const XMLElement& e, const char* attr, std::size_t count,
                            const std::string& where, std::vector<double> fallback) {
  const char* text = e.Attribute(attr);
  if (text == nullptr) {
    if (fallback.empty()) fail(where, std::string("<") + e.Name() + "> has no " + attr + " attribute");
    return fallback;
  }
  std::vector<double> out;
  const char* p = text;
  while (true) {
    while (*p == ' ' || *p == '\t' || *p == '\n' || *p == '\r') ++p;
    if (*p == '\0') break;
    char* end = nullptr;
    errno = 0;
    const double v = std::strtod(p, &end);
    if (end == p || errno == ERANGE || !std::isfinite(v)) {
      fail(where, std::string("<") + e.Name() + " " + attr + "=\"" + text + "\"> is not " +
                      std::to_string(count) + " finite number(s)");
    }
    out.push_back(v);
    p = end;
  }
  if (out.size() != count) {
    fail(where, std::string("<") + e.Name() + " " + attr + "=\"" + text + "\"> needs " +
                    std::to_string(count) + " number(s)");
  }
  return out;
}

double number(const XMLElement& e, const char* attr, const std::string& where, double fallback) {
  return numbers(e, attr, 1, where, {fallback})[0];
}

Vector3 vec3(const std::vector<double>& v) { return {v[0], v[1], v[2]}; }

Transform origin_of(const XMLElement& parent, const std::string& where) {
  const XMLElement* o = parent.FirstChildElement("origin");
  if (o == nullptr) return {};
  return Transform::from_xyz_rpy(vec3(numbers(*o, "xyz", 3, where, {0, 0, 0})),
                                 vec3(numbers(*o, "rpy", 3, where, {0, 0, 0})));
}

InertialSpec inertial_of(const XMLElement& link, const std::string& where) {
  InertialSpec spec;
  const XMLElement* in = link.FirstChildElement("inertial");
  if (in == nullptr) return spec;  // URDF: a link without <inertial> is massless
  const XMLElement* mass = in->FirstChildElement("mass");
  if (mass == nullptr) fail(where, "<inertial> has no <mass value=...>");
  spec.mass_kg = numbers(*mass, "value", 1, where, {})[0];
  const XMLElement* i = in->FirstChildElement("inertia");
  if (i == nullptr) fail(where, "<inertial> has no <inertia ixx=... iyy=... izz=...>");
  // All six are required (as urdfdom does): a missing one is an error, not a silent zero.
  const auto moment = [&](const char* name) { return numbers(*i, name, 1, where, {})[0]; };
  const double ixx = moment("ixx"), iyy = moment("iyy"), izz = moment("izz");
  const double ixy = moment("ixy"), ixz = moment("ixz"), iyz = moment("iyz");
  Matrix3 inertia;
  inertia << ixx, ixy, ixz, ixy, iyy, iyz, ixz, iyz, izz;
  // <inertial><origin> places the inertia frame in the link frame.
  const Transform o = origin_of(*in, where);
  spec.com_m = o.translation;
  spec.inertia_com_kg_m2 = o.rotation * inertia * o.rotation.transpose();
  return spec;
}

JointType type_of(const XMLElement& joint, const std::string& where) {
  const char* t = joint.Attribute("type");
  const std::string type = t ? t : "";
  if (type == "revolute") return JointType::kRevolute;
  if (type == "continuous") return JointType::kContinuous;
  if (type == "prismatic") return JointType::kPrismatic;
  if (type == "fixed") return JointType::kFixed;
  fail(where, "type '" + type + "' is not supported (accepted: revolute, continuous, prismatic, fixed)");
}

std::string link_attr(const XMLElement& joint, const char* tag, const std::string& where) {
  const XMLElement* e = joint.FirstChildElement(tag);
  const char* link = e ? e->Attribute("link") : nullptr;
  if (link == nullptr) fail(where, std::string("has no <") + tag + " link=...>");
  return link;
}

struct UrdfJoint {
  JointSpec spec;
  std::string parent, child;
};

UrdfJoint joint_of(const XMLElement& e) {
  UrdfJoint j;
  j.spec.name = name_of(e, "joint");
  const std::string where = "joint '" + j.spec.name + "'";
  j.spec.type = type_of(e, where);
  j.parent = link_attr(e, "parent", where);
  j.child = link_attr(e, "child", where);
  if (e.FirstChildElement("mimic")) fail(where, "<mimic> is not supported");
  j.spec.origin = origin_of(e, where);
  if (const XMLElement* axis = e.FirstChildElement("axis")) {
    j.spec.axis = vec3(numbers(*axis, "xyz", 3, where, {1, 0, 0}));
  }
  if (const XMLElement* lim = e.FirstChildElement("limit")) {
    JointLimits& l = j.spec.limits;
    l.lower = number(*lim, "lower", where, l.lower);
    l.upper = number(*lim, "upper", where, l.upper);
    l.velocity = number(*lim, "velocity", where, l.velocity);
    l.effort = number(*lim, "effort", where, l.effort);
  }
  return j;
}

struct Parsed {
  std::vector<std::string> link_order;  // document order
  std::map<std::string, InertialSpec> inertials;
  std::map<std::string, UrdfJoint> joint_by_child;
  std::map<std::string, std::map<std::string, std::string>> children;  // parent -> joint name -> child
};

Parsed parse_elements(const XMLElement& robot) {
  Parsed p;
  for (const XMLElement* e = robot.FirstChildElement("link"); e; e = e->NextSiblingElement("link")) {
    const std::string name = name_of(*e, "link");
    if (p.inertials.count(name)) fail("link '" + name + "'", "is defined twice");
    p.inertials[name] = inertial_of(*e, "link '" + name + "'");
    p.link_order.push_back(name);
  }
  std::set<std::string> joint_names;
  for (const XMLElement* e = robot.FirstChildElement("joint"); e; e = e->NextSiblingElement("joint")) {
    UrdfJoint j = joint_of(*e);
    const std::string where = "joint '" + j.spec.name + "'";
    if (!joint_names.insert(j.spec.name).second) fail(where, "is defined twice");
    for (const std::string* l : {&j.parent, &j.child}) {
      if (!p.inertials.count(*l)) fail(where, "names link '" + *l + "', which is not defined");
    }
    if (j.parent == j.child) fail(where, "connects link '" + j.child + "' to itself");
    const auto other = p.joint_by_child.find(j.child);
    if (other != p.joint_by_child.end()) {
      fail(where, "link '" + j.child + "' is already the child of joint '" + other->second.spec.name +
                      "' (a closed loop; only trees are supported)");
    }
    p.children[j.parent][j.spec.name] = j.child;
    p.joint_by_child.emplace(j.child, std::move(j));
  }
  return p;
}

std::string root_of(const Parsed& p) {
  std::vector<std::string> roots;
  for (const std::string& l : p.link_order) {
    if (!p.joint_by_child.count(l)) roots.push_back(l);
  }
  if (roots.empty()) fail("<robot>", "every link is the child of a joint: the joints form a loop");
  if (roots.size() > 1) {
    fail("<robot>", "links '" + roots[0] + "' and '" + roots[1] +
                        "' both have no parent joint (the URDF must be one connected tree)");
  }
  return roots[0];
}

// Depth first, children in joint-name order: the order Pinocchio's URDF parser gives.
void add_subtree(const Parsed& p, const std::string& link, Model& model, std::size_t& added) {
  const auto kids = p.children.find(link);
  if (kids == p.children.end()) return;
  for (const auto& [joint, child] : kids->second) {
    const UrdfJoint& j = p.joint_by_child.at(child);
    model.add_link(LinkSpec{child, link, j.spec, p.inertials.at(child)});
    ++added;
    add_subtree(p, child, model, added);
  }
}

}  // namespace

Model Model::from_urdf(std::string_view urdf_text) {
  tinyxml2::XMLDocument doc;
  if (doc.Parse(urdf_text.data(), urdf_text.size()) != tinyxml2::XML_SUCCESS) {
    fail("XML error at line " + std::to_string(doc.ErrorLineNum()), doc.ErrorStr());
  }
  const XMLElement* robot = doc.FirstChildElement("robot");
  if (robot == nullptr) fail("document", "no <robot> element");
  const Parsed parsed = parse_elements(*robot);
  if (parsed.link_order.empty()) fail("<robot>", "has no <link>");
  const std::string root = root_of(parsed);
  Model model(root);
  std::size_t added = 0;
  add_subtree(parsed, root, model, added);
  if (added + 1 != parsed.link_order.size()) {
    for (const std::string& l : parsed.link_order) {
      bool reached = l == root;
      for (const Link& ml : model.links()) reached = reached || ml.name == l;
      if (!reached) fail("link '" + l + "'", "is not connected to the root '" + root + "' (its joints form a loop)");
    }
  }
  return model;
}

Model Model::from_urdf_file(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw ConfigError("URDF: cannot read file '" + path + "'");
  std::ostringstream text;
  text << in.rdbuf();
  try {
    return from_urdf(text.str());
  } catch (const ConfigError& e) {
    throw ConfigError(path + ": " + e.what());
  }
}

}  // namespace servoloop::dynamics
