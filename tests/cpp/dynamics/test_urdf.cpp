// URDF parsing: the structure it builds, and a clear ConfigError for every unsupported or broken
// input, naming the element.
#include <gtest/gtest.h>

#include <string>

#include "servoloop/core/error.hpp"
#include "servoloop/dynamics/algorithms.hpp"

namespace {

using namespace servoloop::dynamics;
using servoloop::ConfigError;

const std::string kFile = std::string(SERVOLOOP_TEST_DATA) + "/urdf/mixed6.urdf";

std::string robot(const std::string& body) { return "<robot name='r'>" + body + "</robot>"; }

const char* kLinkA = "<link name='a'/>";
const char* kLinkB = "<link name='b'><inertial><mass value='1'/><inertia ixx='1' ixy='0' ixz='0' iyy='1' iyz='0' izz='1'/></inertial></link>";

std::string joint(const std::string& type, const std::string& extra = "") {
  return "<joint name='j' type='" + type + "'><parent link='a'/><child link='b'/>" + extra + "</joint>";
}

/// The ConfigError message of parsing `text`, or "" when it parses.
std::string error_of(const std::string& text) {
  try {
    (void)Model::from_urdf(text);
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "";
}

TEST(Urdf, MixedArmStructure) {
  const Model m = Model::from_urdf_file(kFile);
  EXPECT_EQ(m.nv(), 6u);
  EXPECT_EQ(m.joint_names(), (std::vector<std::string>{"j1", "j2", "j3", "j4", "j5", "j6"}));
  EXPECT_EQ(m.links().size(), 9u);
  EXPECT_EQ(m.links()[m.link_index("camera")].body, 3);  // welded to l4, the 4th body
  EXPECT_EQ(m.bodies()[2].type, JointType::kPrismatic);
  EXPECT_EQ(m.bodies()[3].type, JointType::kContinuous);
  EXPECT_DOUBLE_EQ(m.bodies()[0].limits.effort, 80.0);
  EXPECT_DOUBLE_EQ(m.bodies()[2].limits.upper, 0.25);
  EXPECT_TRUE(std::isinf(m.bodies()[3].limits.upper));
  EXPECT_DOUBLE_EQ(m.bodies()[3].limits.velocity, 6.0);
  EXPECT_NEAR(m.bodies()[4].axis.norm(), 1.0, 1e-15);
  // Fixed links added their mass: l4 (0.8) + camera (0.35), l6 (0.3) + tool (0.2).
  EXPECT_DOUBLE_EQ(m.bodies()[3].inertia.mass_kg, 1.15);
  EXPECT_DOUBLE_EQ(m.bodies()[5].inertia.mass_kg, 0.5);
  EXPECT_EQ(m.gravity(), Vector3(0, 0, -9.81));
}

TEST(Urdf, ParsesWhatTheSpecAllows) {
  const Model m = Model::from_urdf(robot(std::string(kLinkA) + kLinkB + joint("continuous")));
  EXPECT_EQ(m.nv(), 1u);
  EXPECT_EQ(m.bodies()[0].axis, Vector3::UnitX());  // URDF default axis
}

TEST(Urdf, ErrorsNameTheElementAndTheReason) {
  const std::string ab = std::string(kLinkA) + kLinkB;
  struct Case {
    std::string text, expected;
  };
  const Case cases[] = {
      {"<robot", "XML error"},
      {"<notarobot/>", "no <robot> element"},
      {robot(""), "has no <link>"},
      {robot(ab + joint("floating")), "joint 'j': type 'floating' is not supported (accepted: revolute"},
      {robot(ab + joint("planar")), "type 'planar' is not supported"},
      {robot(ab + "<joint name='j'><parent link='a'/><child link='b'/></joint>"), "type '' is not supported"},
      {robot(ab + joint("revolute", "<origin xyz='1 2'/>")), "joint 'j': <origin xyz=\"1 2\"> needs 3 number(s)"},
      {robot(ab + joint("revolute", "<axis xyz='1 x 0'/>")), "is not 3 finite number(s)"},
      {robot(ab + joint("revolute", "<axis xyz='0 0 0'/>")), "axis must be a finite non-zero vector"},
      {robot(ab + joint("revolute", "<limit lower='1' upper='-1'/>")), "limit lower > upper"},
      {robot(ab + joint("revolute", "<mimic joint='k'/>")), "<mimic> is not supported"},
      {robot(std::string(kLinkA) + "<link name='b'><inertial><inertia ixx='1' ixy='0' ixz='0' iyy='1' iyz='0' izz='1'/></inertial></link>" +
             joint("revolute")), "link 'b': <inertial> has no <mass value=...>"},
      {robot(std::string(kLinkA) + "<link name='b'><inertial><mass value='-1'/><inertia ixx='1' ixy='0' ixz='0' iyy='1' iyz='0' izz='1'/></inertial></link>" +
             joint("revolute")), "link 'b' (joint 'j'): mass -1.000000 kg must be finite and >= 0"},
      {robot(std::string(kLinkA) + "<link name='b'><inertial><mass value='1'/><inertia ixx='1' ixy='0' ixz='0' iyy='1' iyz='0' izz='-3'/></inertial></link>" +
             joint("revolute")), "link 'b' (joint 'j'): inertia tensor is not positive semi-definite"},
      {robot(std::string(kLinkA) + "<link name='b'><inertial><mass value='1'/></inertial></link>" + joint("revolute")),
       "<inertial> has no <inertia"},
      {robot(std::string(kLinkA) + "<link name='b'><inertial><mass value='1'/><inertia ixx='1' iyy='1' izz='1'/></inertial></link>" +
             joint("revolute")), "link 'b': <inertia> has no ixy attribute"},
      {robot(ab + "<joint name='j' type='fixed'><parent link='a'/><child link='c'/></joint>"),
       "joint 'j': names link 'c', which is not defined"},
      {robot(ab + joint("fixed") + "<joint name='k' type='fixed'><parent link='b'/><child link='a'/></joint>"),
       "every link is the child of a joint: the joints form a loop"},
      {robot(ab + "<link name='c'/>" + joint("fixed") +
             "<joint name='k' type='fixed'><parent link='c'/><child link='b'/></joint>"),
       "link 'b' is already the child of joint 'j' (a closed loop"},
      {robot(ab + "<link name='c'/>"), "both have no parent joint"},
      {robot(ab + "<link name='c'/><link name='d'/>" + joint("fixed") +
             "<joint name='k' type='fixed'><parent link='c'/><child link='d'/></joint>" +
             "<joint name='l' type='fixed'><parent link='d'/><child link='c'/></joint>"),
       "link 'c': is not connected to the root 'a'"},
      {robot(ab + kLinkA), "link 'a': is defined twice"},
      {robot("<link/>"), "has no name attribute"},
  };
  for (const Case& c : cases) {
    const std::string message = error_of(c.text);
    EXPECT_NE(message.find(c.expected), std::string::npos) << "input: " << c.text << "\nmessage: " << message;
  }
}

TEST(Urdf, FileErrorsNameTheFile) {
  try {
    (void)Model::from_urdf_file("/nonexistent/arm.urdf");
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/arm.urdf"), std::string::npos);
  }
}

TEST(ModelBuild, RejectsBadLinks) {
  Model m("base");
  LinkSpec ok{"l", "base", {"j", JointType::kRevolute, {}, Vector3::UnitZ(), {}}, {1.0, Vector3::Zero(), Matrix3::Identity()}};
  LinkSpec orphan = ok;
  orphan.parent = "nowhere";
  EXPECT_THROW(m.add_link(orphan), ConfigError);
  LinkSpec asym = ok;
  asym.inertial.inertia_com_kg_m2(0, 1) = 0.5;
  EXPECT_THROW(m.add_link(asym), ConfigError);
  LinkSpec bad_rotation = ok;
  bad_rotation.joint.origin.rotation(0, 0) = 2.0;
  EXPECT_THROW(m.add_link(bad_rotation), ConfigError);
  m.add_link(ok);
  EXPECT_THROW(m.add_link(ok), ConfigError);  // duplicate link name
  LinkSpec same_joint = ok;
  same_joint.name = "l2";
  EXPECT_THROW(m.add_link(same_joint), ConfigError);  // duplicate joint name
  EXPECT_THROW(m.set_gravity({0, 0, NAN}), ConfigError);
  EXPECT_THROW((void)m.link_index("nope"), ConfigError);
}

}  // namespace
