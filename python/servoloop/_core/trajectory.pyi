"""
Filters, actuator limits, trajectory generators and feedforward
"""
from __future__ import annotations
import collections.abc
import numpy
import numpy.typing
import typing
__all__: list[str] = ['Biquad', 'CubicSplineTrajectory', 'FirstOrderLowPass', 'InverseDynamicsModel', 'JerkLimitedFilter', 'JerkProfile', 'MinimumJerkTrajectory', 'MotionLimits', 'MotionState', 'MovingAverage', 'PerJointModel', 'RateLimiter', 'SCurveTrajectory', 'Saturation', 'Trajectory', 'TrajectorySample', 'TrapezoidalTrajectory', 'feedforward', 'plan_time_optimal', 'project_into_limits', 'scurve_peak_velocity']
class MotionLimits:
    """
    Symmetric |v|, |a|, |j| limits [u/s, u/s^2, u/s^3]
    """
    def __init__(self, max_velocity: typing.SupportsFloat | typing.SupportsIndex, max_acceleration: typing.SupportsFloat | typing.SupportsIndex, max_jerk: typing.SupportsFloat | typing.SupportsIndex = ...) -> None:
        ...
    def __repr__(self) -> str:
        ...
    @property
    def max_acceleration(self) -> float:
        ...
    @max_acceleration.setter
    def max_acceleration(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def max_jerk(self) -> float:
        ...
    @max_jerk.setter
    def max_jerk(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def max_velocity(self) -> float:
        ...
    @max_velocity.setter
    def max_velocity(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
class MotionState:
    """
    Position [u], velocity [u/s], acceleration [u/s^2]
    """
    def __init__(self, position: typing.SupportsFloat | typing.SupportsIndex = 0.0, velocity: typing.SupportsFloat | typing.SupportsIndex = 0.0, acceleration: typing.SupportsFloat | typing.SupportsIndex = 0.0) -> None:
        ...
    def __repr__(self) -> str:
        ...
    @property
    def acceleration(self) -> float:
        ...
    @acceleration.setter
    def acceleration(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def position(self) -> float:
        ...
    @position.setter
    def position(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def velocity(self) -> float:
        ...
    @velocity.setter
    def velocity(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
class TrajectorySample:
    """
    Position [u], velocity [u/s], acceleration [u/s^2], jerk [u/s^3]
    """
    def __iter__(self) -> collections.abc.Iterator:
        ...
    def __repr__(self) -> str:
        ...
    @property
    def acceleration(self) -> float:
        ...
    @property
    def jerk(self) -> float:
        ...
    @property
    def position(self) -> float:
        ...
    @property
    def velocity(self) -> float:
        ...
class Trajectory:
    """
    A one-axis setpoint generator on [0, duration]
    """
    @typing.overload
    def sample(self, t: typing.SupportsFloat | typing.SupportsIndex) -> TrajectorySample:
        """
        Position, velocity, acceleration, jerk at t [s]
        """
    @typing.overload
    def sample(self, t: typing.Annotated[numpy.typing.ArrayLike, numpy.float64]) -> numpy.typing.NDArray[numpy.float64]:
        """
        Samples at an array of times: shape t.shape + (4,), columns p, v, a, j
        """
    @property
    def duration(self) -> float:
        """
        Length of the motion [s]
        """
class JerkProfile(Trajectory):
    """
    Piecewise-constant-jerk motion
    """
    @property
    def end(self) -> MotionState:
        ...
    @property
    def segments(self) -> list:
        """
        (start_s, duration_s, jerk) of each segment
        """
    @property
    def start(self) -> MotionState:
        ...
class SCurveTrajectory(Trajectory):
    """
    Time-optimal jerk-limited rest-to-rest S-curve
    """
    def __init__(self, start_position: typing.SupportsFloat | typing.SupportsIndex, end_position: typing.SupportsFloat | typing.SupportsIndex, limits: MotionLimits) -> None:
        ...
    @property
    def limits(self) -> MotionLimits:
        ...
    @property
    def peak_velocity(self) -> float:
        ...
    @property
    def phase_durations(self) -> numpy.typing.NDArray[numpy.float64]:
        """
        Durations of the 7 phases [s]
        """
    @property
    def profile(self) -> JerkProfile:
        ...
class TrapezoidalTrajectory(Trajectory):
    """
    Time-optimal rest-to-rest trapezoidal velocity
    """
    def __init__(self, start_position: typing.SupportsFloat | typing.SupportsIndex, end_position: typing.SupportsFloat | typing.SupportsIndex, max_velocity: typing.SupportsFloat | typing.SupportsIndex, max_acceleration: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def acceleration_time(self) -> float:
        ...
    @property
    def cruise_time(self) -> float:
        ...
    @property
    def peak_velocity(self) -> float:
        ...
    @property
    def triangular(self) -> bool:
        ...
class MinimumJerkTrajectory(Trajectory):
    """
    Quintic between two boundary states
    """
    @staticmethod
    def from_limits(start_position: typing.SupportsFloat | typing.SupportsIndex, end_position: typing.SupportsFloat | typing.SupportsIndex, limits: MotionLimits) -> MinimumJerkTrajectory:
        """
        Rest to rest in the shortest duration within the limits
        """
    def __init__(self, start: MotionState, end: MotionState, duration: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def coefficients(self) -> numpy.typing.NDArray[numpy.float64]:
        """
        c0..c5 of p(t) = sum c_k t^k
        """
class CubicSplineTrajectory(Trajectory):
    """
    Clamped cubic spline through waypoints
    """
    def __init__(self, times: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], positions: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], start_velocity: typing.SupportsFloat | typing.SupportsIndex = 0.0, end_velocity: typing.SupportsFloat | typing.SupportsIndex = 0.0) -> None:
        ...
    @property
    def knot_velocities(self) -> numpy.typing.NDArray[numpy.float64]:
        ...
    @property
    def knots(self) -> numpy.typing.NDArray[numpy.float64]:
        ...
class Saturation:
    """
    y = min(max(x, lower), upper)
    """
    def __init__(self, lower: typing.SupportsFloat | typing.SupportsIndex, upper: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @typing.overload
    def update(self, x: typing.SupportsFloat | typing.SupportsIndex) -> float:
        """
        Saturated x; non-finite x holds the output
        """
    @typing.overload
    def update(self, x: typing.Annotated[numpy.typing.ArrayLike, numpy.float64]) -> numpy.typing.NDArray[numpy.float64]:
        """
        update() applied to each element in order; same shape out
        """
    @property
    def lower(self) -> float:
        ...
    @property
    def output(self) -> float:
        ...
    @property
    def rejected_count(self) -> int:
        ...
    @property
    def saturated(self) -> bool:
        ...
    @property
    def upper(self) -> float:
        ...
class RateLimiter:
    """
    Output rises at most at rise_rate, falls at fall_rate
    """
    def __init__(self, rise_rate: typing.SupportsFloat | typing.SupportsIndex, fall_rate: typing.SupportsFloat | typing.SupportsIndex, dt_s: typing.SupportsFloat | typing.SupportsIndex, initial: typing.SupportsFloat | typing.SupportsIndex = 0.0) -> None:
        ...
    def reset(self, y: typing.SupportsFloat | typing.SupportsIndex = 0.0) -> None:
        ...
    @typing.overload
    def update(self, x: typing.SupportsFloat | typing.SupportsIndex) -> float:
        """
        One sample; non-finite x holds the output
        """
    @typing.overload
    def update(self, x: typing.Annotated[numpy.typing.ArrayLike, numpy.float64]) -> numpy.typing.NDArray[numpy.float64]:
        """
        update() applied to each element in order; same shape out
        """
    @property
    def fall_rate(self) -> float:
        ...
    @property
    def limited(self) -> bool:
        ...
    @property
    def output(self) -> float:
        ...
    @property
    def rejected_count(self) -> int:
        ...
    @property
    def rise_rate(self) -> float:
        ...
class JerkLimitedFilter:
    """
    Online jerk-limited setpoint filter
    """
    def __init__(self, limits: MotionLimits, dt_s: typing.SupportsFloat | typing.SupportsIndex, initial_position: typing.SupportsFloat | typing.SupportsIndex = 0.0) -> None:
        ...
    @typing.overload
    def reset(self, state: MotionState) -> bool:
        ...
    @typing.overload
    def reset(self, position: typing.SupportsFloat | typing.SupportsIndex) -> bool:
        ...
    @typing.overload
    def update(self, target: typing.SupportsFloat | typing.SupportsIndex) -> TrajectorySample:
        """
        One sample towards target
        """
    @typing.overload
    def update(self, targets: typing.Annotated[numpy.typing.ArrayLike, numpy.float64]) -> numpy.typing.NDArray[numpy.float64]:
        """
        One sample per target: shape (n, 4), columns p, v, a, j
        """
    @property
    def dt(self) -> ...:
        """
        Deprecated alias of dt_s
        """
    @property
    def dt_s(self) -> float:
        """
        Sample period [s]
        """
    @property
    def limits(self) -> MotionLimits:
        ...
    @property
    def rejected_count(self) -> int:
        ...
    @property
    def state(self) -> MotionState:
        ...
    @property
    def target(self) -> float:
        ...
    @property
    def time_to_target(self) -> float:
        ...
class FirstOrderLowPass:
    """
    First-order low-pass
    """
    @staticmethod
    def from_cutoff(cutoff_hz: typing.SupportsFloat | typing.SupportsIndex, dt_s: typing.SupportsFloat | typing.SupportsIndex, discretization: str = 'tustin') -> FirstOrderLowPass:
        ...
    @staticmethod
    def from_time_constant(tau_s: typing.SupportsFloat | typing.SupportsIndex, dt_s: typing.SupportsFloat | typing.SupportsIndex, discretization: str = 'tustin') -> FirstOrderLowPass:
        ...
    def reset(self, x: typing.SupportsFloat | typing.SupportsIndex = 0.0) -> None:
        ...
    @typing.overload
    def update(self, x: typing.SupportsFloat | typing.SupportsIndex) -> float:
        """
        One sample; non-finite x holds the output
        """
    @typing.overload
    def update(self, x: typing.Annotated[numpy.typing.ArrayLike, numpy.float64]) -> numpy.typing.NDArray[numpy.float64]:
        """
        update() applied to each element in order; same shape out
        """
    @property
    def coefficients(self) -> tuple:
        """
        (b, a) as scipy.signal uses them
        """
    @property
    def cutoff_hz(self) -> float:
        ...
    @property
    def discretization(self) -> str:
        ...
    @property
    def dt(self) -> ...:
        """
        Deprecated alias of dt_s
        """
    @property
    def dt_s(self) -> float:
        """
        Sample period [s]
        """
    @property
    def output(self) -> float:
        ...
    @property
    def pole(self) -> float:
        ...
    @property
    def rejected_count(self) -> int:
        ...
class MovingAverage:
    """
    Mean of the last `window` samples
    """
    def __init__(self, window: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    def reset(self, x: typing.SupportsFloat | typing.SupportsIndex = 0.0) -> None:
        ...
    @typing.overload
    def update(self, x: typing.SupportsFloat | typing.SupportsIndex) -> float:
        """
        One sample; non-finite x holds the output
        """
    @typing.overload
    def update(self, x: typing.Annotated[numpy.typing.ArrayLike, numpy.float64]) -> numpy.typing.NDArray[numpy.float64]:
        """
        update() applied to each element in order; same shape out
        """
    @property
    def output(self) -> float:
        ...
    @property
    def rejected_count(self) -> int:
        ...
    @property
    def window(self) -> int:
        ...
class Biquad:
    """
    Second-order section, direct form II transposed
    """
    @staticmethod
    def butterworth_low_pass(cutoff_hz: typing.SupportsFloat | typing.SupportsIndex, dt_s: typing.SupportsFloat | typing.SupportsIndex) -> Biquad:
        ...
    @staticmethod
    def notch(center_hz: typing.SupportsFloat | typing.SupportsIndex, q: typing.SupportsFloat | typing.SupportsIndex, dt_s: typing.SupportsFloat | typing.SupportsIndex) -> Biquad:
        ...
    def __init__(self, b: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], a: typing.Annotated[numpy.typing.ArrayLike, numpy.float64]) -> None:
        """
        From scipy-style (b, a) of 3 entries each (normalised by a[0])
        """
    def magnitude(self, frequency_hz: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], dt_s: typing.SupportsFloat | typing.SupportsIndex) -> numpy.typing.NDArray[numpy.float64]:
        """
        |H| at each frequency [Hz]
        """
    def reset(self, x: typing.SupportsFloat | typing.SupportsIndex = 0.0) -> None:
        ...
    @typing.overload
    def update(self, x: typing.SupportsFloat | typing.SupportsIndex) -> float:
        """
        One sample; non-finite x holds the output
        """
    @typing.overload
    def update(self, x: typing.Annotated[numpy.typing.ArrayLike, numpy.float64]) -> numpy.typing.NDArray[numpy.float64]:
        """
        update() applied to each element in order; same shape out
        """
    @property
    def coefficients(self) -> tuple:
        """
        (b, a) as scipy.signal uses them
        """
    @property
    def output(self) -> float:
        ...
    @property
    def poles(self) -> numpy.typing.NDArray[numpy.complex128]:
        ...
    @property
    def rejected_count(self) -> int:
        ...
    @property
    def zeros(self) -> numpy.typing.NDArray[numpy.complex128]:
        ...
class InverseDynamicsModel:
    """
    tau = ID(q, qd, qdd); implemented in C++ (PerJointModel, rigid-body models)
    """
    def inverse_dynamics(self, q: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], qd: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], qdd: typing.Annotated[numpy.typing.ArrayLike, numpy.float64]) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]:
        ...
    @property
    def dof(self) -> int:
        ...
class PerJointModel(InverseDynamicsModel):
    """
    tau_i = M_i qdd_i + b_i qd_i + c_i sign(qd_i)
    """
    def __init__(self, inertia: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], viscous: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], coulomb: typing.Annotated[numpy.typing.ArrayLike, numpy.float64]) -> None:
        """
        Per joint [kg m^2, N m s/rad, N m]; a number applies to every joint (the arrays set dof)
        """
    @property
    def coulomb(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]:
        ...
    @property
    def inertia(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]:
        ...
    @property
    def viscous(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]:
        ...
def feedforward(model: InverseDynamicsModel, q_d: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], qd_d: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], qdd_d: typing.Annotated[numpy.typing.ArrayLike, numpy.float64]) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]:
    """
    u_ff = ID(q_d, qd_d, qdd_d)
    """
def plan_time_optimal(start: MotionState, target_position: typing.SupportsFloat | typing.SupportsIndex, limits: MotionLimits) -> JerkProfile:
    """
    Fastest motion from start to rest at target_position within the limits
    """
def project_into_limits(state: MotionState, limits: MotionLimits) -> MotionState:
    """
    Nearest state from which the limits can be kept
    """
def scurve_peak_velocity(distance: typing.SupportsFloat | typing.SupportsIndex, limits: MotionLimits) -> float:
    """
    Peak velocity of the rest-to-rest S-curve over |distance|
    """
