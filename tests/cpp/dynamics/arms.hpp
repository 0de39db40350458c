#pragma once
// Models shared by the dynamics tests.
#include "servoloop/dynamics/model.hpp"

namespace servoloop::dynamics::test {

/// Two-link planar arm in the x-y plane (joints about z), gravity g along -y: link i has length
/// l_i, mass m_i with its centre lc_i along the link and inertia i_i about it (z).
struct PlanarArm {
  double l1 = 1.0, lc1 = 0.45, m1 = 2.0, i1 = 0.17;
  double l2 = 0.8, lc2 = 0.35, m2 = 1.5, i2 = 0.08;
  double g = 9.81;

  Model model() const {
    Model m("base");
    Matrix3 in1 = Matrix3::Zero(), in2 = Matrix3::Zero();
    in1(1, 1) = in1(2, 2) = i1;
    in2(1, 1) = in2(2, 2) = i2;
    m.add_link({"link1", "base", {"shoulder", JointType::kRevolute, {}, Vector3::UnitZ(), {}},
                {m1, Vector3(lc1, 0, 0), in1}});
    m.add_link({"link2", "link1",
                {"elbow", JointType::kRevolute, Transform::from_xyz_rpy({l1, 0, 0}, {0, 0, 0}), Vector3::UnitZ(), {}},
                {m2, Vector3(lc2, 0, 0), in2}});
    m.set_gravity({0.0, -g, 0.0});
    return m;
  }
};

}  // namespace servoloop::dynamics::test
