"""Rigid-body dynamics of fixed-base robot arms and model-based controllers (C++ core).

The same free-function names as C++ ``servoloop::dynamics``; the Python versions allocate and
return numpy arrays. Conventions (docs/dynamics.md): one coordinate per moving joint (a
continuous joint is one angle), six-vectors linear part first, Jacobians at the link origin with
world-aligned axes (Pinocchio's ``LOCAL_WORLD_ALIGNED``).

>>> import numpy as np
>>> from servoloop import dynamics as dyn
>>> m = dyn.Model("base")
>>> m.add_link("arm", "base", "shoulder", axis=[0, 0, 1], mass=1.0, com=[0.5, 0, 0])
>>> m.gravity = np.array([0.0, -9.81, 0.0])
>>> float(dyn.gravity(m, np.zeros(1))[0])  # holding torque of 1 kg at 0.5 m [N m]
4.905
"""

from __future__ import annotations

from ._core import dynamics as _d

__all__ = [
    "JointType", "Model", "rnea", "crba", "aba", "gravity", "nonlinear_effects", "coriolis_matrix",
    "forward_kinematics", "frame_placement", "frame_jacobian", "ComputedTorque", "GravityPd",
    "RigidBodyDynamics", "FeedbackLinearization", "LinearizationStatus",
]

JointType = _d.JointType
Model = _d.Model
rnea = _d.rnea
crba = _d.crba
aba = _d.aba
gravity = _d.gravity
nonlinear_effects = _d.nonlinear_effects
coriolis_matrix = _d.coriolis_matrix
forward_kinematics = _d.forward_kinematics
frame_placement = _d.frame_placement
frame_jacobian = _d.frame_jacobian
ComputedTorque = _d.ComputedTorque
GravityPd = _d.GravityPd
RigidBodyDynamics = _d.RigidBodyDynamics
FeedbackLinearization = _d.FeedbackLinearization
LinearizationStatus = _d.LinearizationStatus
