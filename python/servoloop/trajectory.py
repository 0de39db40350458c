"""Filters, actuator limits, trajectory generators and feedforward of servoloop's C++ core.

The same names as in C++ (``servoloop::control``), bound in ``servoloop._core.trajectory``;
floats in and out for one sample, numpy arrays for many (``update(x_array)`` runs the filter
over the array in order, ``trajectory.sample(t_array)`` returns columns p, v, a, j).
Equations: docs/filters.md and docs/limits_and_trajectories.md.

>>> from servoloop.trajectory import SCurveTrajectory, MotionLimits
>>> s = SCurveTrajectory(0.0, 1.0, MotionLimits(1.0, 2.0, 10.0))
>>> round(s.duration, 12)
1.7
"""

from __future__ import annotations

from ._core import trajectory as _t

__all__ = [
    # values and the generator interface
    "MotionLimits", "MotionState", "TrajectorySample", "Trajectory",
    # generators
    "JerkProfile", "SCurveTrajectory", "TrapezoidalTrajectory", "MinimumJerkTrajectory",
    "CubicSplineTrajectory", "plan_time_optimal", "project_into_limits", "scurve_peak_velocity",
    # actuator limits
    "Saturation", "RateLimiter", "JerkLimitedFilter",
    # filters
    "FirstOrderLowPass", "MovingAverage", "Biquad",
    # feedforward
    "InverseDynamicsModel", "PerJointModel", "feedforward",
]

MotionLimits = _t.MotionLimits
MotionState = _t.MotionState
TrajectorySample = _t.TrajectorySample
Trajectory = _t.Trajectory
JerkProfile = _t.JerkProfile
SCurveTrajectory = _t.SCurveTrajectory
TrapezoidalTrajectory = _t.TrapezoidalTrajectory
MinimumJerkTrajectory = _t.MinimumJerkTrajectory
CubicSplineTrajectory = _t.CubicSplineTrajectory
plan_time_optimal = _t.plan_time_optimal
project_into_limits = _t.project_into_limits
scurve_peak_velocity = _t.scurve_peak_velocity
Saturation = _t.Saturation
RateLimiter = _t.RateLimiter
JerkLimitedFilter = _t.JerkLimitedFilter
FirstOrderLowPass = _t.FirstOrderLowPass
MovingAverage = _t.MovingAverage
Biquad = _t.Biquad
InverseDynamicsModel = _t.InverseDynamicsModel
PerJointModel = _t.PerJointModel
feedforward = _t.feedforward
