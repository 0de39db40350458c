"""Linear systems and estimation: python-control's names and return values, servoloop's C++ core.

Port code by changing the import::

    import servoloop.lti as ct          # instead of: import control as ct
    K, S, E = ct.lqr(A, B, Q, R)

Models, analysis, design, discretization, time responses and observers run in C++
(``servoloop._core.lti``); this module adds python-control's calling conventions (a system or its
matrices, 1-D inputs, keyword spellings) and the parts that call user Python code
(:func:`linearize`, :class:`ExtendedKalmanFilter`). Any python-control ``StateSpace`` is accepted
where a system is expected.
"""
from __future__ import annotations

import math
from collections import namedtuple
from typing import Any, Callable, Optional, Sequence

import numpy as np

from servoloop._core import ArgumentError
from servoloop._core import lti as _lti

__all__ = [
    "StateSpace", "ss", "DesignError", "ArgumentError", "poles", "is_stable", "equilibrium",
    "setpoint_response",
    "feedforward", "ctrb", "obsv", "is_controllable", "is_observable", "is_stabilizable",
    "is_detectable", "uncontrollable_modes", "unobservable_modes", "pbh_margin", "poly", "acker",
    "place", "care", "dare", "care_residual", "dare_residual", "lyap", "dlyap", "lqr", "dlqr",
    "lqe", "dlqe", "c2d", "sample_system", "expm", "van_loan", "linearize", "lsim", "step_info",
    "Luenberger", "KalmanFilter", "SteadyStateKalmanFilter", "AlphaBetaParams", "AlphaBetaFilter",
    "alpha_beta_gains", "alpha_beta_gamma_gains", "DisturbanceObserver", "ExtendedKalmanFilter",
]

StateSpace = _lti.StateSpace
DesignError = _lti.DesignError
Luenberger = _lti.Luenberger
KalmanFilter = _lti.KalmanFilter
SteadyStateKalmanFilter = _lti.SteadyStateKalmanFilter
AlphaBetaParams = _lti.AlphaBetaParams
AlphaBetaFilter = _lti.AlphaBetaFilter
alpha_beta_gains = _lti.alpha_beta_gains
alpha_beta_gamma_gains = _lti.alpha_beta_gamma_gains
DisturbanceObserver = _lti.DisturbanceObserver
expm = _lti.expm
van_loan = _lti.van_loan

Equilibrium = namedtuple("Equilibrium", "x nullspace exists")
SetpointResponse = namedtuple("SetpointResponse", "x_ss error")


def _mat(M: Any) -> np.ndarray:
    """A float64 2-D array (a scalar becomes 1x1, a 1-D sequence a row as in python-control)."""
    return np.array(M, dtype=float, ndmin=2)


def _vec(v: Any) -> np.ndarray:
    return np.atleast_1d(np.asarray(v, dtype=float)).ravel()


def _opt(M: Any) -> Optional[np.ndarray]:
    return None if M is None else _mat(M)


def _dt_of(sys: Any) -> Optional[float]:
    dt = getattr(sys, "dt", None)
    if dt is None or dt is False or dt == 0:
        return None
    if dt is True:  # python-control: discrete with unspecified sample time
        return 1.0
    return float(dt)


def ss(A: Any, B: Any = None, C: Any = None, D: Any = None, dt: Optional[float] = None) -> StateSpace:
    """A servoloop StateSpace from matrices, from ours, or from a python-control system."""
    if B is None and hasattr(A, "A"):
        if isinstance(A, StateSpace):
            return A
        return StateSpace(_mat(A.A), _mat(A.B), _mat(A.C), _mat(A.D), _dt_of(A))
    A = _mat(A)
    return StateSpace(A, _mat(B), _opt(C), _opt(D), dt)


def _pair(a: Any, b: Any, which: str) -> tuple[np.ndarray, np.ndarray, bool]:
    """(A, B or C, discrete) from (A, B) matrices or a system (then b is ignored)."""
    if hasattr(a, "A"):
        s = ss(a)
        return _mat(s.A), _mat(s.B if which == "B" else s.C), s.dt is not None
    return _mat(a), _mat(b), False


def poles(sys: Any) -> np.ndarray:
    """Eigenvalues of A (sorted by real part)."""
    return _lti.poles(ss(sys))


def is_stable(sys: Any, margin: float = 0.0) -> bool:
    """max Re(p) < -margin [1/s] (continuous) or max |p| < 1 - margin (discrete)."""
    return _lti.is_stable(ss(sys), margin)


def equilibrium(sys: Any, u: Any = None) -> Equilibrium:
    """All equilibria for the constant input u (default 0): x + nullspace @ z for any z."""
    s = ss(sys)
    u = np.zeros(s.ninputs) if u is None else _vec(u)
    return Equilibrium(*_lti.equilibrium(s, u))


def setpoint_response(sys: Any, K: Any, x_d: Any) -> SetpointResponse:
    """Steady state and error of u = K (x_d - x) at the setpoint x_d (discussion Problem 3)."""
    return SetpointResponse(*_lti.setpoint_response(ss(sys), _mat(K), _vec(x_d)))


def feedforward(sys: Any, x_d: Any) -> np.ndarray:
    """The constant input that makes x_d an equilibrium (removes the steady-state error)."""
    return _lti.feedforward(ss(sys), _vec(x_d))


def ctrb(A: Any, B: Any) -> np.ndarray:
    """Controllability matrix [B, AB, ..., A^(n-1) B]."""
    return _lti.ctrb(_mat(A), _mat(B))


def obsv(A: Any, C: Any) -> np.ndarray:
    """Observability matrix [C; CA; ...; C A^(n-1)]."""
    return _lti.obsv(_mat(A), _mat(C))


def _tol(tol: Optional[float]) -> float:
    return -1.0 if tol is None else float(tol)


def is_controllable(A: Any, B: Any = None, tol: Optional[float] = None) -> bool:
    """(A, B) completely controllable, decided by an orthogonal staircase (not the Kalman rank)."""
    a, b, _ = _pair(A, B, "B")
    return _lti.is_controllable(a, b, _tol(tol))


def is_observable(A: Any, C: Any = None, tol: Optional[float] = None) -> bool:
    """(A, C) completely observable."""
    a, c, _ = _pair(A, C, "C")
    return _lti.is_observable(a, c, _tol(tol))


def is_stabilizable(A: Any, B: Any = None, discrete: Optional[bool] = None,
                    tol: Optional[float] = None) -> bool:
    """Every uncontrollable mode is stable (discrete: taken from the system when one is given)."""
    a, b, d = _pair(A, B, "B")
    return _lti.is_stabilizable(a, b, d if discrete is None else discrete, _tol(tol))


def is_detectable(A: Any, C: Any = None, discrete: Optional[bool] = None,
                  tol: Optional[float] = None) -> bool:
    """Every unobservable mode is stable."""
    a, c, d = _pair(A, C, "C")
    return _lti.is_detectable(a, c, d if discrete is None else discrete, _tol(tol))


def uncontrollable_modes(A: Any, B: Any = None, tol: Optional[float] = None) -> np.ndarray:
    """Eigenvalues of A that B cannot move (with multiplicity)."""
    a, b, _ = _pair(A, B, "B")
    return _lti.uncontrollable_modes(a, b, _tol(tol))


def unobservable_modes(A: Any, C: Any = None, tol: Optional[float] = None) -> np.ndarray:
    """Eigenvalues of A that C cannot see (with multiplicity)."""
    a, c, _ = _pair(A, C, "C")
    return _lti.unobservable_modes(a, c, _tol(tol))


def pbh_margin(A: Any, B: Any, eigenvalue: complex) -> float:
    """sigma_min([A - lambda I, B]) / max(|A|_1, |B|_1, 1): zero at an uncontrollable eigenvalue."""
    return _lti.pbh_margin(_mat(A), _mat(B), complex(eigenvalue))


def _poles(p: Any) -> np.ndarray:
    return np.atleast_1d(np.asarray(p, dtype=complex)).ravel()


def poly(roots: Any) -> np.ndarray:
    """Coefficients of prod(s - r) (conjugate pairs required), like numpy.poly."""
    return _lti.poly(_poles(roots))


def acker(A: Any, B: Any, poles: Any) -> np.ndarray:
    """Single-input pole placement by Ackermann's formula: eig(A - B K) = poles."""
    return _lti.acker(_mat(A), _mat(B).reshape(-1, 1) if np.ndim(B) == 1 else _mat(B), _poles(poles))


def place(A: Any, B: Any, p: Any) -> np.ndarray:
    """Robust pole placement (KNV method 0): eig(A - B K) = p; repeats up to rank(B)."""
    return _lti.place(_mat(A), _mat(B), _poles(p))


def care(A: Any, B: Any, Q: Any, R: Any = None, S: Any = None, E: Any = None,
         stabilizing: bool = True, method: Optional[str] = None) -> tuple:
    """Continuous algebraic Riccati equation: (X, L, G) as python-control."""
    _no_descriptor(E, stabilizing)
    B = _mat(B)
    R = np.eye(B.shape[1]) if R is None else _mat(R)
    return _lti.care(_mat(A), B, _mat(Q), R, _opt(S))


def dare(A: Any, B: Any, Q: Any, R: Any = None, S: Any = None, E: Any = None,
         stabilizing: bool = True, method: Optional[str] = None) -> tuple:
    """Discrete algebraic Riccati equation: (X, L, G) as python-control."""
    _no_descriptor(E, stabilizing)
    B = _mat(B)
    R = np.eye(B.shape[1]) if R is None else _mat(R)
    return _lti.dare(_mat(A), B, _mat(Q), R, _opt(S))


def _no_descriptor(E: Any, stabilizing: bool) -> None:
    if E is not None and not np.allclose(_mat(E), np.eye(_mat(E).shape[0])):
        raise ArgumentError("servoloop.lti: descriptor systems (E != I) are not supported")
    if not stabilizing:
        raise ArgumentError("servoloop.lti: only the stabilizing solution is computed")


def care_residual(A: Any, B: Any, Q: Any, R: Any, X: Any, S: Any = None) -> float:
    """Frobenius norm of the CARE left-hand side at X."""
    return _lti.care_residual(_mat(A), _mat(B), _mat(Q), _mat(R), _mat(X), _opt(S))


def dare_residual(A: Any, B: Any, Q: Any, R: Any, X: Any, S: Any = None) -> float:
    """Frobenius norm of the DARE left-hand side at X."""
    return _lti.dare_residual(_mat(A), _mat(B), _mat(Q), _mat(R), _mat(X), _opt(S))


def lyap(A: Any, Q: Any) -> np.ndarray:
    """X with A X + X A' + Q = 0."""
    return _lti.lyap(_mat(A), _mat(Q))


def dlyap(A: Any, Q: Any) -> np.ndarray:
    """X with A X A' - X + Q = 0."""
    return _lti.dlyap(_mat(A), _mat(Q))


def _lq_args(args: Sequence[Any], want_discrete: bool, name: str):
    """(A, B, Q, R, N) from python-control's forms (sys, Q, R[, N]) or (A, B, Q, R[, N])."""
    if len(args) and hasattr(args[0], "A"):
        s = ss(args[0])
        if want_discrete and s.dt is None:
            raise ArgumentError(f"{name}: the system must be discrete")
        if not want_discrete and s.dt is not None:
            raise ArgumentError(f"{name}: the system must be continuous (use dlqr)")
        A, B, rest = _mat(s.A), _mat(s.B), list(args[1:])
    else:
        if len(args) < 4:
            raise TypeError(f"{name}: expected ({name}(sys, Q, R[, N]) or {name}(A, B, Q, R[, N])")
        A, B, rest = _mat(args[0]), _mat(args[1]), list(args[2:])
    if len(rest) < 2:
        raise TypeError(f"{name}: Q and R are required")
    Q, R = _mat(rest[0]), _mat(rest[1])
    N = _opt(rest[2]) if len(rest) > 2 else None
    return A, B, Q, R, N


def _with_integral_action(A, B, C_int):
    """Augment x' = A x + B u with integrator states z' = C_int x (python-control's rule)."""
    C_int = _mat(C_int)
    n, m, k = A.shape[0], B.shape[1], C_int.shape[0]
    if C_int.shape[1] != n:
        raise ArgumentError("integral_action must have as many columns as there are states")
    Aa = np.block([[A, np.zeros((n, k))], [C_int, np.zeros((k, k))]])
    Ba = np.vstack([B, np.zeros((k, m))])
    return Aa, Ba


def lqr(*args: Any, integral_action: Any = None, method: Optional[str] = None, **kw: Any) -> tuple:
    """Continuous LQR: (K, S, E) with u = -K x, like python-control's lqr."""
    A, B, Q, R, N = _lq_args(args, False, "lqr")
    if "N" in kw:
        N = _opt(kw.pop("N"))
    if kw:
        raise TypeError(f"lqr: unexpected keywords {sorted(kw)}")
    if integral_action is not None:
        if not hasattr(args[0], "A"):
            raise ArgumentError("lqr: integral_action needs the system form lqr(sys, Q, R)")
        A, B = _with_integral_action(A, B, integral_action)
    return _lti.lqr(A, B, Q, R, N)


def dlqr(*args: Any, integral_action: Any = None, method: Optional[str] = None, **kw: Any) -> tuple:
    """Discrete LQR: (K, S, E) with u[k] = -K x[k]."""
    A, B, Q, R, N = _lq_args(args, True, "dlqr") if hasattr(args[0], "A") else \
        _lq_args(args, False, "dlqr")
    if "N" in kw:
        N = _opt(kw.pop("N"))
    if kw:
        raise TypeError(f"dlqr: unexpected keywords {sorted(kw)}")
    if integral_action is not None:
        A, B = _with_integral_action(A, B, integral_action)
        k = _mat(integral_action).shape[0]
        A[-k:, -k:] = np.eye(k)  # discrete integrator z[k+1] = z[k] + C_int x[k]
    return _lti.dlqr(A, B, Q, R, N)


def _lqe_args(args: Sequence[Any], name: str):
    if hasattr(args[0], "A"):
        s = ss(args[0])
        A, G, C, rest = _mat(s.A), _mat(s.B), _mat(s.C), list(args[1:])
    else:
        if len(args) < 5:
            raise TypeError(f"{name}: expected {name}(sys, QN, RN[, NN]) or {name}(A, G, C, QN, RN[, NN])")
        A, G, C, rest = _mat(args[0]), _mat(args[1]), _mat(args[2]), list(args[3:])
    QN, RN = _mat(rest[0]), _mat(rest[1])
    NN = _opt(rest[2]) if len(rest) > 2 else None
    return A, G, C, QN, RN, NN


def lqe(*args: Any, **kw: Any) -> tuple:
    """Continuous Kalman-Bucy estimator gain: (L, P, E) like python-control's lqe."""
    A, G, C, QN, RN, NN = _lqe_args(args, "lqe")
    NN = _opt(kw.pop("NN", None)) if "NN" in kw else NN
    return _lti.lqe(A, G, C, QN, RN, NN)


def dlqe(*args: Any, gain: str = "predictor", **kw: Any) -> tuple:
    """Discrete Kalman gain: (L, P, E). gain="predictor" (python-control): x[k+1|k] =
    A x[k|k-1] + B u + L (y - C x[k|k-1]); gain="filter" (MATLAB's M): x[k|k] = x[k|k-1] +
    M (y - C x[k|k-1]), with L = A M. P is the a-priori covariance in both cases."""
    A, G, C, QN, RN, NN = _lqe_args(args, "dlqe")
    NN = _opt(kw.pop("NN", None)) if "NN" in kw else NN
    return _lti.dlqe(A, G, C, QN, RN, gain, NN)


def c2d(sys: Any, Ts: float, method: str = "zoh", prewarp_frequency: Optional[float] = None) -> StateSpace:
    """Discretize with zoh, foh, tustin/bilinear (optionally prewarped), euler or backward_diff."""
    return _lti.c2d(ss(sys), float(Ts), method, prewarp_frequency)


sample_system = c2d


def linearize(f: Callable, x0: Any, u0: Any = None, step: Optional[float] = None) -> tuple:
    """(A, B, f0): Jacobians of x' = f(x, u) at (x0, u0) and f0 = f(x0, u0).

    Ridders' method (Richardson-extrapolated central differences with a shrinking step and an
    error estimate that picks the best tableau entry), per input variable and output entry:
    typically 1e-10 or better for smooth f, with f free to use the math module (f sees float
    entries; no complex step). ``step`` overrides the initial step (default 0.1 max(1, |x_j|)).
    """
    x0 = _vec(x0)
    u0 = np.zeros(0) if u0 is None else _vec(u0)
    n, m = x0.size, u0.size
    z0 = np.concatenate([x0, u0])

    def g(z: np.ndarray) -> np.ndarray:
        return np.asarray(f(z[:n].copy(), z[n:].copy()), dtype=float).ravel()

    f0 = g(z0)
    if f0.size != n:
        raise ArgumentError(f"linearize: f(x, u) must return {n} entries (one per state), got {f0.size}")
    J = np.empty((n, n + m))
    for j in range(n + m):
        h0 = step if step is not None else 0.1 * max(1.0, abs(z0[j]))
        J[:, j] = _ridders(g, z0, j, h0)
    return J[:, :n], J[:, n:], f0


def _ridders(g: Callable, z0: np.ndarray, j: int, h: float, shrink: float = 1.4,
             levels: int = 12) -> np.ndarray:
    """Derivative of g along coordinate j by Ridders' extrapolation (Numerical Recipes dfridr),
    vectorized: each output keeps the tableau entry with the smallest error estimate."""
    con2 = shrink * shrink
    e = np.zeros_like(z0)
    e[j] = 1.0

    def central(step: float) -> np.ndarray:
        return (g(z0 + step * e) - g(z0 - step * e)) / (2.0 * step)

    tab = [[central(h)]]
    best = tab[0][0].copy()
    err = np.full(best.shape, np.inf)
    for i in range(1, levels):
        h /= shrink
        row = [central(h)]
        fac = con2
        for k in range(1, i + 1):
            row.append((row[k - 1] * fac - tab[i - 1][k - 1]) / (fac - 1.0))
            fac *= con2
            e_k = np.maximum(np.abs(row[k] - row[k - 1]), np.abs(row[k] - tab[i - 1][k - 1]))
            better = e_k <= err
            err = np.where(better, e_k, err)
            best = np.where(better, row[k], best)
        # Stop once the newest diagonal entry is much worse than the best: rounding has taken over.
        if np.all(np.abs(row[i] - tab[i - 1][i - 1]) >= 2.0 * err):
            break
        tab.append(row)
    return best


def lsim(sys: Any, U: Any = 0.0, T: Any = None, X0: Any = None) -> tuple:
    """(yout, T, xout) as python-control's ``control.matlab.lsim``: rows are time points, yout is
    1-D for a SISO system; inputs are held between the times T (exact zero-order hold)."""
    s = ss(sys)
    if T is None:
        raise ArgumentError("lsim: T (time points) is required")
    T = _vec(T)
    U = np.asarray(U, dtype=float)
    if U.ndim == 0:
        U = np.full((T.size, s.ninputs), float(U))
    elif U.ndim == 1:
        U = U.reshape(-1, 1) if s.ninputs == 1 else U.reshape(1, -1).repeat(T.size, 0)
    X0 = None if X0 is None else _vec(X0)
    y, x = _lti.lsim(s, np.ascontiguousarray(U), T, X0)
    if s.ninputs == 1 and s.noutputs == 1:
        y = y[:, 0]
    return y, T, x


_STEP_KEYS = ("RiseTime", "SettlingTime", "SettlingMin", "SettlingMax", "Overshoot", "Undershoot",
              "Peak", "PeakTime", "SteadyStateValue")

# python-control's keyword aliases of step_info (its canonical name -> the alias it accepts).
_STEP_INFO_ALIASES = {"timepts": "T", "timepts_num": "T_num", "final_output": "yfinal"}


def _alias(kwargs: dict, name: str, value: Any) -> Any:
    """value, or the python-control alias of `name` popped from kwargs (not both)."""
    alias = _STEP_INFO_ALIASES[name]
    if alias not in kwargs:
        return value
    if value is not None:
        raise TypeError(f"step_info: give {name} or {alias}, not both")
    return kwargs.pop(alias)


def _samples_step_info(T: np.ndarray, y: np.ndarray, y_final: float, threshold: float,
                       rise_limits: tuple) -> dict:
    """python-control's step_info figures read off samples y(T) that settle at y_final."""
    info = dict.fromkeys(_STEP_KEYS, math.nan)
    info["Peak"] = info["PeakTime"] = math.inf
    if not math.isfinite(y_final):
        return info
    sign = np.sign(y_final)
    signed = sign * y

    def first_at(fraction: float) -> Optional[int]:
        reached = np.flatnonzero(sign * (y - fraction * y_final) >= 0)
        return int(reached[0]) if reached.size else None

    low, high = first_at(rise_limits[0]), first_at(rise_limits[1])
    if low is not None and high is not None:
        info["RiseTime"] = float(T[high] - T[low])
        info["SettlingMin"] = float(min(y[high:].min(), y_final))
        info["SettlingMax"] = float(max(y[high:].max(), y_final))
    outside = np.flatnonzero(np.abs(y / y_final - 1.0) >= threshold)
    settled = int(outside[-1]) + 1 if outside.size else 0
    if settled < T.size:  # else still outside the band at the last sample
        info["SettlingTime"] = float(T[settled])
    excess = abs(signed.max()) - abs(y_final)
    info["Overshoot"] = float(abs(100.0 * excess / y_final)) if excess > 0 else 0.0
    lowest = y[int(signed.argmin())]
    info["Undershoot"] = float(-100.0 * lowest / y_final) if sign * lowest < 0 else 0.0
    peak = int(np.abs(y).argmax())
    info["Peak"], info["PeakTime"] = float(abs(y[peak])), float(T[peak])
    info["SteadyStateValue"] = float(y_final)
    return info


def _dc_gain(s: StateSpace) -> np.ndarray:
    """Steady state of a unit step on each input: D - C A^-1 B (continuous), D + C (I - A)^-1 B."""
    A = _mat(s.A) - (np.eye(s.nstates) if s.dt is not None else 0.0)
    return _mat(s.D) - _mat(s.C) @ np.linalg.solve(A, _mat(s.B))


def step_info(sysdata: Any, timepts: Any = None, timepts_num: Optional[int] = None,
              final_output: Any = None, params: Any = None, SettlingTimeThreshold: float = 0.02,
              RiseTimeLimits: tuple = (0.1, 0.9), **kwargs: Any) -> Any:
    """Step response figures with python-control's signature, keys and definitions.

    ``sysdata`` is a system or measured step response data y with its times ``T`` (python-control's
    shapes: y of shape (len(T),) for SISO, (noutputs, ninputs, len(T)) for MIMO). A system
    without T is evaluated on its exact continuous response (root finding, no grid); a system
    with T on the exact samples y(T), as python-control does. ``final_output`` (yfinal) is the
    steady state: default the DC gain for a system, the last sample for data. ``timepts_num``
    is accepted for python-control's calls and not needed. SISO: a dict; MIMO: a list (outputs)
    of lists (inputs) of dicts. PeakTime is inf when the exact response only approaches its
    peak (no overshoot); python-control reports the end of its time grid.
    """
    timepts = _alias(kwargs, "timepts", timepts)
    final_output = _alias(kwargs, "final_output", final_output)
    _alias(kwargs, "timepts_num", timepts_num)
    if kwargs:
        raise TypeError(f"step_info: unexpected keywords {sorted(kwargs)}")
    if params is not None:
        raise ArgumentError("step_info: params is for nonlinear systems, which servoloop.lti does "
                            "not simulate")
    T = None if timepts is None else np.asarray(timepts, dtype=float)
    if T is not None and T.ndim == 0:
        raise ArgumentError("step_info: T must be the array of sample times (a duration alone is "
                            "not supported)")
    if hasattr(sysdata, "A"):  # a system (ours or python-control's StateSpace), else data
        s = ss(sysdata)
        siso = s.ninputs == 1 and s.noutputs == 1
        if T is None and final_output is None:
            lo, hi = RiseTimeLimits
            rows = [[_lti.step_info(s, SettlingTimeThreshold, lo, hi, j, i) for j in range(s.ninputs)]
                    for i in range(s.noutputs)]
            return rows[0][0] if siso else rows
        if T is None:
            raise ArgumentError("step_info: final_output with a system needs T (the exact response "
                                "settles at the DC gain)")
        T = _vec(T)
        # y[i, j, k]: output i at T[k] for a unit step on input j, from rest.
        steps = [np.tile(np.eye(s.ninputs)[j], (T.size, 1)) for j in range(s.ninputs)]
        Y = np.stack([_lti.lsim(s, U, T, None)[0] for U in steps]).transpose(2, 0, 1)
        finals = _dc_gain(s) if final_output is None else np.array(final_output, dtype=float, ndmin=2)
    else:
        Y = np.asarray(sysdata, dtype=float)
        siso = Y.ndim == 1 or (Y.ndim == 2 and Y.shape[0] == 1)
        if siso:
            Y = Y.reshape(1, 1, -1)
        elif Y.ndim != 3:
            raise ArgumentError(f"step_info: response data of shape {Y.shape}: expected (len(T),) or "
                                "(noutputs, ninputs, len(T))")
        if T is None or T.ravel().size != Y.shape[2]:
            raise ArgumentError("step_info: response data needs T, one time per sample")
        T = T.ravel()
        finals = Y[:, :, -1] if final_output is None else np.array(final_output, dtype=float, ndmin=2)
    rows = [[_samples_step_info(T, Y[i, j], float(finals[i, j]), SettlingTimeThreshold, RiseTimeLimits)
             for j in range(Y.shape[1])] for i in range(Y.shape[0])]
    return rows[0][0] if siso else rows


class ExtendedKalmanFilter:
    """EKF with user models: f(x, u) -> x_next, F(x, u) -> df/dx, h(x) -> y, H(x) -> dh/dx.

    The covariance arithmetic matches servoloop's KalmanFilter (Joseph-form update), so with
    f = A x + B u and h = C x it reproduces KalmanFilter to rounding. P0 is the prior covariance
    of x0 before the first update. For the control loop use the C++ ExtendedKalmanFilter<Model>.
    """

    def __init__(self, f: Callable, F: Callable, h: Callable, H: Callable, Q: Any, R: Any,
                 x0: Any, P0: Any):
        self._f, self._F, self._h, self._H = f, F, h, H
        self.Q, self.R = _mat(Q), _mat(R)
        self.x = _vec(x0).copy()
        self.P = _mat(P0).copy()
        self.K = np.zeros((self.x.size, self.R.shape[0]))

    def predict(self, u: Any) -> None:
        u = _vec(u)
        F = _mat(self._F(self.x, u))
        self.x = _vec(self._f(self.x, u))
        self.P = F @ self.P @ F.T + self.Q

    def update(self, y: Any) -> bool:
        y = _vec(y)
        if y.size != self.R.shape[0] or not np.all(np.isfinite(y)):
            return False
        H = _mat(self._H(self.x))
        r = y - _vec(self._h(self.x))
        PHt = self.P @ H.T
        S = H @ PHt + self.R
        try:
            Lc = np.linalg.cholesky(S)
        except np.linalg.LinAlgError:
            return False
        self.K = np.linalg.solve(Lc.T, np.linalg.solve(Lc, PHt.T)).T
        self.x = self.x + self.K @ r
        IKH = np.eye(self.x.size) - self.K @ H
        self.P = IKH @ self.P @ IKH.T + self.K @ self.R @ self.K.T
        return True
