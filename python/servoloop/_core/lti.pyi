"""
linear systems: analysis, design, observers
"""
from __future__ import annotations
import numpy
import numpy.typing
import servoloop._core
import typing
__all__: list[str] = ['AlphaBetaFilter', 'AlphaBetaParams', 'DesignError', 'DisturbanceObserver', 'KalmanFilter', 'Luenberger', 'StateSpace', 'SteadyStateKalmanFilter', 'acker', 'alpha_beta_gains', 'alpha_beta_gamma_gains', 'c2d', 'care', 'care_residual', 'controllability_staircase', 'ctrb', 'dare', 'dare_residual', 'dlqe', 'dlqr', 'dlyap', 'equilibrium', 'expm', 'feedforward', 'is_controllable', 'is_detectable', 'is_observable', 'is_stabilizable', 'is_stable', 'lqe', 'lqr', 'lsim', 'lyap', 'obsv', 'pbh_margin', 'place', 'poles', 'poly', 'setpoint_response', 'step_info', 'uncontrollable_modes', 'unobservable_modes', 'van_loan']
class DesignError(servoloop._core.Error):
    pass
class StateSpace:
    """
    x' = A x + B u, y = C x + D u (continuous, dt=None) or discrete with sample time dt [s]
    """
    def __init__(self, A: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"], B: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"], C: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"] | None = None, D: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"] | None = None, dt: typing.SupportsFloat | typing.SupportsIndex | None = None) -> None:
        ...
    def __repr__(self) -> str:
        ...
    def is_stable(self, margin: typing.SupportsFloat | typing.SupportsIndex = 0.0) -> bool:
        """
        max Re(p) < -margin (continuous) or max |p| < 1 - margin
        """
    def isdtime(self) -> bool:
        """
        True for a discrete-time model
        """
    def poles(self) -> typing.Annotated[numpy.typing.NDArray[numpy.complex128], "[m, 1]"]:
        """
        eigenvalues of A
        """
    @property
    def A(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, n]"]:
        ...
    @A.setter
    def A(self, arg0: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"]) -> None:
        ...
    @property
    def B(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, n]"]:
        ...
    @B.setter
    def B(self, arg0: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"]) -> None:
        ...
    @property
    def C(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, n]"]:
        ...
    @C.setter
    def C(self, arg0: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"]) -> None:
        ...
    @property
    def D(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, n]"]:
        ...
    @D.setter
    def D(self, arg0: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"]) -> None:
        ...
    @property
    def dt(self) -> float | None:
        """
        sample time [s], None if continuous
        """
    @dt.setter
    def dt(self, arg0: typing.SupportsFloat | typing.SupportsIndex | None) -> None:
        ...
    @property
    def ninputs(self) -> int:
        ...
    @property
    def noutputs(self) -> int:
        ...
    @property
    def nstates(self) -> int:
        ...
class Luenberger:
    """
    x <- A x + B u + L (y - C x - D u)
    """
    def __init__(self, A: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"], B: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"], C: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"], L: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"], x0: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"] = ..., D: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"] = ...) -> None:
        ...
    def reset(self, x0: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"]) -> None:
        ...
    def step(self, u: typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"], y: typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]) -> bool:
        ...
    @property
    def L(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, n]"]:
        ...
    @property
    def rejected(self) -> int:
        ...
    @property
    def x(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]:
        ...
class KalmanFilter:
    def __init__(self, A: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"], B: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"], C: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"], Q: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"], R: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"], x0: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"], P0: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"]) -> None:
        ...
    def predict(self, u: typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]) -> bool:
        ...
    def update(self, y: typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]) -> bool:
        ...
    @property
    def K(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, n]"]:
        ...
    @property
    def P(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, n]"]:
        ...
    @property
    def rejected(self) -> int:
        ...
    @property
    def x(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]:
        ...
class SteadyStateKalmanFilter:
    @staticmethod
    def from_noise(A: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"], B: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"], C: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"], G: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"], QN: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"], RN: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"], x0: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"] = ...) -> SteadyStateKalmanFilter:
        ...
    def __init__(self, A: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"], B: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"], C: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"], M: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"], x0: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"] = ...) -> None:
        ...
    def predict(self, u: typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]) -> bool:
        ...
    def update(self, y: typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]) -> bool:
        ...
    @property
    def M(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, n]"]:
        ...
    @property
    def rejected(self) -> int:
        ...
    @property
    def x(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]:
        ...
class AlphaBetaParams:
    def __init__(self, dt_s: typing.SupportsFloat | typing.SupportsIndex, alpha: typing.SupportsFloat | typing.SupportsIndex, beta: typing.SupportsFloat | typing.SupportsIndex, gamma: typing.SupportsFloat | typing.SupportsIndex = 0.0) -> None:
        ...
    @property
    def alpha(self) -> float:
        ...
    @alpha.setter
    def alpha(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def beta(self) -> float:
        ...
    @beta.setter
    def beta(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def dt_s(self) -> float:
        ...
    @dt_s.setter
    def dt_s(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def gamma(self) -> float:
        ...
    @gamma.setter
    def gamma(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
class AlphaBetaFilter:
    def __init__(self, params: AlphaBetaParams, position_rad: typing.SupportsFloat | typing.SupportsIndex = 0.0) -> None:
        ...
    def reset(self, position_rad: typing.SupportsFloat | typing.SupportsIndex, velocity_rad_s: typing.SupportsFloat | typing.SupportsIndex = 0.0) -> None:
        ...
    def step(self, position_rad: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def acceleration(self) -> float:
        ...
    @property
    def position(self) -> float:
        ...
    @property
    def rejected(self) -> int:
        ...
    @property
    def velocity(self) -> float:
        ...
class DisturbanceObserver:
    def __init__(self, inertia_kgm2: typing.SupportsFloat | typing.SupportsIndex, damping_nms: typing.SupportsFloat | typing.SupportsIndex, dt_s: typing.SupportsFloat | typing.SupportsIndex, bandwidth_rad_s: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    def step(self, torque_nm: typing.SupportsFloat | typing.SupportsIndex, position_rad: typing.SupportsFloat | typing.SupportsIndex) -> bool:
        ...
    @property
    def load_torque(self) -> float:
        ...
    @property
    def position(self) -> float:
        ...
    @property
    def velocity(self) -> float:
        ...
def acker(A: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"], B: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"], poles: typing.Annotated[numpy.typing.ArrayLike, numpy.complex128, "[m, 1]"]) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, n]"]:
    ...
def alpha_beta_gains(dt_s: typing.SupportsFloat | typing.SupportsIndex, accel_std: typing.SupportsFloat | typing.SupportsIndex, quantization_rad: typing.SupportsFloat | typing.SupportsIndex) -> AlphaBetaParams:
    ...
def alpha_beta_gamma_gains(dt_s: typing.SupportsFloat | typing.SupportsIndex, jerk_std: typing.SupportsFloat | typing.SupportsIndex, quantization_rad: typing.SupportsFloat | typing.SupportsIndex) -> AlphaBetaParams:
    ...
def c2d(sys: StateSpace, dt: typing.SupportsFloat | typing.SupportsIndex, method: str = 'zoh', prewarp_frequency: typing.SupportsFloat | typing.SupportsIndex | None = None) -> StateSpace:
    ...
def care(A: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"], B: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"], Q: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"], R: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"], S: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"] | None = None) -> tuple[typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, n]"], typing.Annotated[numpy.typing.NDArray[numpy.complex128], "[m, 1]"], typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, n]"]]:
    """
    (X, L, G)
    """
def care_residual(A: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"], B: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"], Q: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"], R: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"], X: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"], S: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"] | None = None) -> float:
    ...
def controllability_staircase(A: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"], B: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"], tol: typing.SupportsFloat | typing.SupportsIndex = -1.0) -> tuple[typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, n]"], typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, n]"], typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, n]"], int]:
    """
    (Abar, Bbar, Q, ncontrollable)
    """
def ctrb(A: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"], B: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"]) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, n]"]:
    ...
def dare(A: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"], B: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"], Q: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"], R: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"], S: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"] | None = None) -> tuple[typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, n]"], typing.Annotated[numpy.typing.NDArray[numpy.complex128], "[m, 1]"], typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, n]"]]:
    """
    (X, L, G)
    """
def dare_residual(A: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"], B: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"], Q: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"], R: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"], X: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"], S: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"] | None = None) -> float:
    ...
def dlqe(A: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"], G: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"], C: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"], QN: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"], RN: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"], gain: str = 'predictor', NN: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"] | None = None) -> tuple[typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, n]"], typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, n]"], typing.Annotated[numpy.typing.NDArray[numpy.complex128], "[m, 1]"]]:
    """
    (L, P, E); gain='filter' returns MATLAB's M (L = A M)
    """
def dlqr(A: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"], B: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"], Q: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"], R: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"], N: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"] | None = None) -> tuple[typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, n]"], typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, n]"], typing.Annotated[numpy.typing.NDArray[numpy.complex128], "[m, 1]"]]:
    """
    (K, S, E)
    """
def dlyap(A: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"], Q: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"]) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, n]"]:
    """
    X with A X A' - X + Q = 0
    """
def equilibrium(sys: StateSpace, u: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"]) -> tuple[typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"], typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, n]"], bool]:
    """
    (x, nullspace, exists): all equilibria are x + nullspace @ z
    """
def expm(M: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"]) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, n]"]:
    ...
def feedforward(sys: StateSpace, x_d: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"]) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]:
    """
    u_ff with A x_d + B u_ff = 0 (x_d = A x_d + B u_ff discrete)
    """
def is_controllable(A: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"], B: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"], tol: typing.SupportsFloat | typing.SupportsIndex = -1.0) -> bool:
    ...
def is_detectable(A: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"], C: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"], discrete: bool = False, tol: typing.SupportsFloat | typing.SupportsIndex = -1.0) -> bool:
    ...
def is_observable(A: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"], C: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"], tol: typing.SupportsFloat | typing.SupportsIndex = -1.0) -> bool:
    ...
def is_stabilizable(A: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"], B: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"], discrete: bool = False, tol: typing.SupportsFloat | typing.SupportsIndex = -1.0) -> bool:
    ...
def is_stable(sys: StateSpace, margin: typing.SupportsFloat | typing.SupportsIndex = 0.0) -> bool:
    ...
def lqe(A: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"], G: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"], C: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"], QN: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"], RN: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"], NN: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"] | None = None) -> tuple[typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, n]"], typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, n]"], typing.Annotated[numpy.typing.NDArray[numpy.complex128], "[m, 1]"]]:
    """
    (L, P, E)
    """
def lqr(A: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"], B: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"], Q: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"], R: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"], N: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"] | None = None) -> tuple[typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, n]"], typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, n]"], typing.Annotated[numpy.typing.NDArray[numpy.complex128], "[m, 1]"]]:
    """
    (K, S, E)
    """
def lsim(sys: StateSpace, U: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"], T: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"], X0: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"] | None = None) -> tuple[typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, n]"], typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, n]"]]:
    """
    (y, x), rows are time points
    """
def lyap(A: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"], Q: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"]) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, n]"]:
    """
    X with A X + X A' + Q = 0
    """
def obsv(A: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"], C: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"]) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, n]"]:
    ...
def pbh_margin(A: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"], B: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"], eigenvalue: complex | typing.SupportsComplex | typing.SupportsFloat | typing.SupportsIndex) -> float:
    ...
def place(A: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"], B: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"], poles: typing.Annotated[numpy.typing.ArrayLike, numpy.complex128, "[m, 1]"], max_iterations: typing.SupportsInt | typing.SupportsIndex = 50) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, n]"]:
    ...
def poles(sys: StateSpace) -> typing.Annotated[numpy.typing.NDArray[numpy.complex128], "[m, 1]"]:
    """
    eigenvalues of A, sorted
    """
def poly(roots: typing.Annotated[numpy.typing.ArrayLike, numpy.complex128, "[m, 1]"]) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]:
    ...
def setpoint_response(sys: StateSpace, K: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"], x_d: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"]) -> tuple[typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"], typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]]:
    """
    (x_ss, error) of u = K (x_d - x) held at x_d
    """
def step_info(sys: StateSpace, SettlingTimeThreshold: typing.SupportsFloat | typing.SupportsIndex = 0.02, rise_low: typing.SupportsFloat | typing.SupportsIndex = 0.1, rise_high: typing.SupportsFloat | typing.SupportsIndex = 0.9, input: typing.SupportsInt | typing.SupportsIndex = 0, output: typing.SupportsInt | typing.SupportsIndex = 0) -> dict:
    ...
def uncontrollable_modes(A: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"], B: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"], tol: typing.SupportsFloat | typing.SupportsIndex = -1.0) -> typing.Annotated[numpy.typing.NDArray[numpy.complex128], "[m, 1]"]:
    ...
def unobservable_modes(A: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"], C: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"], tol: typing.SupportsFloat | typing.SupportsIndex = -1.0) -> typing.Annotated[numpy.typing.NDArray[numpy.complex128], "[m, 1]"]:
    ...
def van_loan(A: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"], Qc: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"], dt: typing.SupportsFloat | typing.SupportsIndex) -> tuple[typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, n]"], typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, n]"]]:
    """
    (Ad, Qd) for white noise of spectral density Qc
    """
