// Workspace sizing: every buffer the algorithms touch is allocated here, once.
#include "servoloop/dynamics/data.hpp"

namespace servoloop::dynamics {

Data::Data(const Model& model) {
  const std::size_t n = model.nv();
  const auto ni = static_cast<Eigen::Index>(n);
  parent_to_body.resize(n);
  world_to_body.resize(n);
  for (auto* vec : {&v, &a, &f, &c, &u_vec, &p_a, &v_world, &h_composite}) vec->assign(n, Vector6::Zero());
  articulated.assign(n, Matrix6::Zero());
  i_composite.assign(n, Matrix6::Zero());
  i_dot_composite.assign(n, Matrix6::Zero());
  d_inv.assign(n, 0.0);
  u.assign(n, 0.0);
  composite.resize(n);
  for (auto* m : {&s_world, &s_dot, &b, &d, &e}) *m = Matrix6X::Zero(6, ni);
  m_dot = Eigen::MatrixXd::Zero(ni, ni);
  momentum_jacobian = Eigen::MatrixXd::Zero(ni, ni);
  tau = Eigen::VectorXd::Zero(ni);
  qdd = Eigen::VectorXd::Zero(ni);
  mass = Eigen::MatrixXd::Zero(ni, ni);
  coriolis = Eigen::MatrixXd::Zero(ni, ni);
  link_placements.resize(model.links().size());
  zero = Eigen::VectorXd::Zero(ni);
}

}  // namespace servoloop::dynamics
