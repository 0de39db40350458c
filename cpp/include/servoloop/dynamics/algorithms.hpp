#pragma once
// Featherstone's recursive algorithms on a Model with a preallocated Data: noexcept and
// allocation-free. Vectors are in coordinate order (Model::joint_names()); q [rad|m],
// qd [rad/s|m/s], qdd [rad/s^2|m/s^2], tau [N m|N]. A vector of the wrong size yields a
// NaN-filled result (never a read out of bounds): callers that cannot check sizes see it.
#include <cstddef>

#include "servoloop/dynamics/data.hpp"

namespace servoloop::dynamics {

using VecRef = Eigen::Ref<const Eigen::VectorXd>;

/// Inverse dynamics (RNEA): tau = M(q) qdd + C(q, qd) qd + g(q). Result in data.tau.
const Eigen::VectorXd& rnea(const Model& model, Data& data, const VecRef& q, const VecRef& qd,
                            const VecRef& qdd) noexcept;
/// Joint-space inertia matrix M(q) (CRBA), both triangles filled. Result in data.mass.
const Eigen::MatrixXd& crba(const Model& model, Data& data, const VecRef& q) noexcept;
/// Forward dynamics (ABA): qdd = M^-1 (tau - C qd - g). Result in data.qdd.
const Eigen::VectorXd& aba(const Model& model, Data& data, const VecRef& q, const VecRef& qd,
                           const VecRef& tau) noexcept;
/// Generalized gravity g(q) [N m|N] (the torque that holds q still). Result in data.tau.
const Eigen::VectorXd& gravity(const Model& model, Data& data, const VecRef& q) noexcept;
/// C(q, qd) qd + g(q) [N m|N]. Result in data.tau.
const Eigen::VectorXd& nonlinear_effects(const Model& model, Data& data, const VecRef& q,
                                         const VecRef& qd) noexcept;
/// The Christoffel-consistent Coriolis matrix: C_ij = sum_k Gamma_ijk qd_k, so C qd are the
/// Coriolis/centrifugal torques and dM/dt - 2C is skew-symmetric. Result in data.coriolis.
const Eigen::MatrixXd& coriolis_matrix(const Model& model, Data& data, const VecRef& q,
                                       const VecRef& qd) noexcept;
/// Placement of every link frame in the base frame at q. Result in data.link_placements.
void forward_kinematics(const Model& model, Data& data, const VecRef& q) noexcept;
/// Jacobian of link `link` (index into model.links()) at its frame origin with world-aligned
/// axes (Pinocchio's LOCAL_WORLD_ALIGNED): rows [v (m/s); w (rad/s)] per unit qd. Also runs
/// forward_kinematics. False (J untouched) when J is not 6 x nv or link is out of range.
bool frame_jacobian(const Model& model, Data& data, const VecRef& q, std::size_t link,
                    Eigen::Ref<Matrix6X> jacobian) noexcept;

}  // namespace servoloop::dynamics
