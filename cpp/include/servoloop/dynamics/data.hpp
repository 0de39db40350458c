#pragma once
// Preallocated workspace of the algorithms in algorithms.hpp: sized from a Model once, then every
// algorithm call reuses it and allocates nothing. One Data per thread and model.
#include <vector>

#include "servoloop/dynamics/model.hpp"

namespace servoloop::dynamics {

struct Data {
  explicit Data(const Model& model);

  // Per body (coordinate order).
  std::vector<Transform> parent_to_body;  ///< body frame in its parent body frame at q
  std::vector<Transform> world_to_body;   ///< body frame in the base frame at q
  std::vector<Vector6> v, a, f;           ///< local velocity, acceleration, force
  std::vector<Vector6> c, u_vec, p_a;     ///< ABA bias acceleration, IA S, bias force
  std::vector<Matrix6> articulated;       ///< ABA articulated inertia
  std::vector<double> d_inv, u;           ///< ABA 1 / (S^T IA S), tau - S^T pA
  std::vector<Inertia> composite;         ///< CRBA composite inertia (local)
  // World-frame quantities of coriolis_matrix().
  Matrix6X s_world, s_dot, b, d, e;
  std::vector<Vector6> v_world, h_composite;
  std::vector<Matrix6> i_composite, i_dot_composite;
  Eigen::MatrixXd m_dot, momentum_jacobian;  ///< dM/dt and N = d(M qd)/dq at fixed qd

  // Results.
  Eigen::VectorXd tau;         ///< rnea / gravity / nonlinear_effects [N m|N]
  Eigen::VectorXd qdd;         ///< aba [rad/s^2|m/s^2]
  Eigen::MatrixXd mass;        ///< crba, full symmetric [kg m^2|kg]
  Eigen::MatrixXd coriolis;    ///< coriolis_matrix [N m s/rad|N s/m]
  std::vector<Transform> link_placements;  ///< forward_kinematics: every link frame in the base frame
  Eigen::VectorXd zero;        ///< zeros, for gravity() and nonlinear_effects()
};

}  // namespace servoloop::dynamics
