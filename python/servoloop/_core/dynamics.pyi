"""
rigid-body dynamics, computed torque, feedback linearization
"""
from __future__ import annotations
import collections.abc
import numpy
import numpy.typing
import servoloop._core.trajectory
import typing
__all__: list[str] = ['ComputedTorque', 'FeedbackLinearization', 'GravityPd', 'JointType', 'LinearizationStatus', 'Model', 'RigidBodyDynamics', 'aba', 'coriolis_matrix', 'crba', 'forward_kinematics', 'frame_jacobian', 'frame_placement', 'gravity', 'nonlinear_effects', 'rnea']
class JointType:
    """
    Members:
    
      revolute
    
      continuous
    
      prismatic
    
      fixed
    """
    __members__: typing.ClassVar[dict[str, JointType]]
    continuous: typing.ClassVar[JointType]
    fixed: typing.ClassVar[JointType]
    prismatic: typing.ClassVar[JointType]
    revolute: typing.ClassVar[JointType]
    @typing.overload
    def __eq__(self, other: JointType) -> bool:
        ...
    @typing.overload
    def __eq__(self, other: typing.Any) -> bool:
        ...
    def __getstate__(self) -> int:
        ...
    def __hash__(self) -> int:
        ...
    def __index__(self) -> int:
        ...
    def __init__(self, value: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    def __int__(self) -> int:
        ...
    @typing.overload
    def __ne__(self, other: JointType) -> bool:
        ...
    @typing.overload
    def __ne__(self, other: typing.Any) -> bool:
        ...
    def __repr__(self) -> str:
        ...
    def __setstate__(self, state: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    def __str__(self) -> str:
        ...
    @property
    def name(self) -> str:
        ...
    @property
    def value(self) -> int:
        ...
class Model:
    """
    fixed-base rigid-body tree: links, joints (one coordinate each), gravity
    """
    @staticmethod
    def from_urdf(text: str) -> Model:
        """
        parse URDF text; ConfigError names the element at fault
        """
    @staticmethod
    def from_urdf_file(path: str) -> Model:
        ...
    def __init__(self, root_link: str = 'base_link') -> None:
        ...
    def __repr__(self) -> str:
        ...
    def add_link(self, name: str, parent: str, joint: str, type: JointType = ..., xyz: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"] = ..., rpy: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"] = ..., axis: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"] = ..., mass: typing.SupportsFloat | typing.SupportsIndex = 0.0, com: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"] = ..., inertia: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 3]"] = ..., lower: typing.SupportsFloat | typing.SupportsIndex = ..., upper: typing.SupportsFloat | typing.SupportsIndex = ..., velocity: typing.SupportsFloat | typing.SupportsIndex = ..., effort: typing.SupportsFloat | typing.SupportsIndex = ...) -> None:
        """
        add a link below `parent` through joint `joint`: origin xyz [m] / rpy [rad], axis, mass [kg], com [m] and inertia about it [kg m^2] in the link frame, limits [rad|m, rad/s|m/s, N m|N]
        """
    def link_index(self, name: str) -> int:
        ...
    @property
    def effort_limits(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]:
        ...
    @property
    def gravity(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[3, 1]"]:
        """
        [m/s^2] in the base frame
        """
    @gravity.setter
    def gravity(self, arg1: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"]) -> None:
        ...
    @property
    def joint_names(self) -> list[str]:
        ...
    @property
    def joint_types(self) -> list[JointType]:
        ...
    @property
    def link_names(self) -> list[str]:
        ...
    @property
    def lower_limits(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]:
        ...
    @property
    def nv(self) -> int:
        """
        number of coordinates (moving joints)
        """
    @property
    def upper_limits(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]:
        ...
    @property
    def velocity_limits(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]:
        ...
class ComputedTorque:
    """
    tau = M(q)(qdd_d + Kd e' + Kp e) + C qd + g: error poles of s^2 + Kd s + Kp
    """
    def __init__(self, model: Model, kp: typing.SupportsFloat | typing.SupportsIndex | typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"], kd: typing.SupportsFloat | typing.SupportsIndex | typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"]) -> None:
        """
        kp [1/s^2], kd [1/s]: one number for every joint or one per joint
        """
    def update(self, q: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"], qd: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"], q_d: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"], qd_d: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"], qdd_d: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"]) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]:
        """
        torque [N m|N]; zeros and ok=False on bad input
        """
    @property
    def ok(self) -> bool:
        ...
class GravityPd:
    """
    tau = g(q) + Kp (q_d - q) + Kd (qd_d - qd)
    """
    def __init__(self, model: Model, kp: typing.SupportsFloat | typing.SupportsIndex | typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"], kd: typing.SupportsFloat | typing.SupportsIndex | typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"]) -> None:
        """
        kp [N m/rad|N/m], kd [N m s/rad|N s/m]: one number for every joint or one per joint
        """
    def update(self, q: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"], qd: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"], q_d: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"], qd_d: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"]) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]:
        ...
    @property
    def ok(self) -> bool:
        ...
class RigidBodyDynamics(servoloop._core.trajectory.InverseDynamicsModel):
    """
    InverseDynamicsModel for servoloop.trajectory.feedforward: tau = rnea(q, qd, qdd)
    """
    def __init__(self, model: Model) -> None:
        ...
class LinearizationStatus:
    """
    Members:
    
      ok
    
      saturated
    
      singular
    
      bad_input
    """
    __members__: typing.ClassVar[dict[str, LinearizationStatus]]
    bad_input: typing.ClassVar[LinearizationStatus]
    ok: typing.ClassVar[LinearizationStatus]
    saturated: typing.ClassVar[LinearizationStatus]
    singular: typing.ClassVar[LinearizationStatus]
    @typing.overload
    def __eq__(self, other: LinearizationStatus) -> bool:
        ...
    @typing.overload
    def __eq__(self, other: typing.Any) -> bool:
        ...
    def __getstate__(self) -> int:
        ...
    def __hash__(self) -> int:
        ...
    def __index__(self) -> int:
        ...
    def __init__(self, value: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    def __int__(self) -> int:
        ...
    @typing.overload
    def __ne__(self, other: LinearizationStatus) -> bool:
        ...
    @typing.overload
    def __ne__(self, other: typing.Any) -> bool:
        ...
    def __repr__(self) -> str:
        ...
    def __setstate__(self, state: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    def __str__(self) -> str:
        ...
    @property
    def name(self) -> str:
        ...
    @property
    def value(self) -> int:
        ...
class FeedbackLinearization:
    """
    u = g(x)^-1 (v - f(x)) for y' = f(x) + g(x) u; u = 0 and status singular when g is near singular
    """
    def __init__(self, state_dim: typing.SupportsInt | typing.SupportsIndex, input_dim: typing.SupportsInt | typing.SupportsIndex, f: collections.abc.Callable, g: collections.abc.Callable, min_singular_value: typing.SupportsFloat | typing.SupportsIndex = 1e-09, max_condition: typing.SupportsFloat | typing.SupportsIndex = 1000000000.0, u_max: typing.SupportsFloat | typing.SupportsIndex | typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"] | None = None) -> None:
        ...
    def update(self, x: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"], v: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"]) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]:
        """
        u [units of u]; zeros when status is singular or bad_input
        """
    @property
    def condition(self) -> float:
        ...
    @property
    def smallest_singular_value(self) -> float:
        ...
    @property
    def status(self) -> LinearizationStatus:
        ...
def aba(model: Model, q: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"], qd: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"], tau: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"]) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]:
    """
    forward dynamics qdd [rad/s^2|m/s^2]
    """
def coriolis_matrix(model: Model, q: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"], qd: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"]) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, n]"]:
    """
    Christoffel-consistent C(q, qd): dM/dt - 2C skew
    """
def crba(model: Model, q: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"]) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, n]"]:
    """
    joint-space inertia matrix M(q), symmetric
    """
def forward_kinematics(model: Model, q: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"]) -> list[typing.Annotated[numpy.typing.NDArray[numpy.float64], "[4, 4]"]]:
    """
    4x4 placement of every link frame in the base frame, in link order
    """
def frame_jacobian(model: Model, q: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"], link: typing.SupportsInt | typing.SupportsIndex | str) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, n]"]:
    """
    6 x nv Jacobian at the link origin, world-aligned axes (LOCAL_WORLD_ALIGNED), rows [v; w]
    """
def frame_placement(model: Model, q: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"], link: typing.SupportsInt | typing.SupportsIndex | str) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[4, 4]"]:
    """
    4x4 placement of one link (name or index) in the base frame
    """
def gravity(model: Model, q: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"]) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]:
    """
    generalized gravity g(q) [N m|N]
    """
def nonlinear_effects(model: Model, q: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"], qd: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"]) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]:
    """
    C(q, qd) qd + g(q) [N m|N]
    """
def rnea(model: Model, q: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"], qd: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"], qdd: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"]) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]:
    """
    inverse dynamics tau = M qdd + C qd + g [N m|N]
    """
