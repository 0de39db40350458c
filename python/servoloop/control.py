"""Control toolkit: the PID of servoloop's C++ core (``servoloop::control::Pid``).

``Pid(kp, ki=0, kd=0, *, dt, ...)`` takes every option as a scalar (all axes) or an array with
one entry per axis; ``update(r, y, feedforward=..., velocity=...)`` runs the C++ step directly,
floats in and out for one axis, numpy arrays of length n for n axes. docs/pid.md explains the
equations and each option.
"""

from __future__ import annotations

import math
from typing import Any, Iterable, Optional, Sequence, Tuple, Union

import numpy as np

from . import _core

__all__ = ["Pid", "PidParams", "DerivativeMode", "AntiWindup", "PidCompat"]

PidParams = _core.PidParams
DerivativeMode = _core.DerivativeMode
AntiWindup = _core.AntiWindup
PidCompat = _core.PidCompat

ArrayLike = Union[float, Sequence[float], np.ndarray]
Limits = Optional[Tuple[Optional[ArrayLike], Optional[ArrayLike]]]


def _length(value: Any) -> Optional[int]:
    """Number of axes an option names (None for a scalar)."""
    if value is None or isinstance(value, str):
        return None
    arr = np.asarray(value, dtype=object)
    if arr.ndim == 0:
        return None
    if arr.ndim != 1:
        raise _core.ConfigError(f"options must be scalars or 1-d arrays, got shape {arr.shape}")
    return int(arr.shape[0])


def _axes(name: str, value: Any, n: int, default: float = 0.0) -> np.ndarray:
    """value broadcast to n float64 entries (None -> default)."""
    if value is None:
        value = default
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise _core.ConfigError(f"{name} = {value!r}: expected a number or {n} numbers") from exc
    if arr.ndim == 1 and arr.shape[0] != n:
        raise _core.ConfigError(f"{name} has {arr.shape[0]} entries, expected {n} (one per axis)")
    return np.ascontiguousarray(np.broadcast_to(arr, (n,)), dtype=np.float64)


def _limits(name: str, value: Limits, n: int) -> Tuple[np.ndarray, np.ndarray]:
    """(lower, upper) arrays from None or a (lo, hi) pair whose entries may be None."""
    if value is None:
        return np.full(n, -math.inf), np.full(n, math.inf)
    try:
        lo, hi = value
    except (TypeError, ValueError) as exc:
        raise _core.ConfigError(f"{name} = {value!r}: expected (lower, upper) or None") from exc
    return _axes(name + "[0]", lo, n, -math.inf), _axes(name + "[1]", hi, n, math.inf)


def _modes(name: str, value: Union[str, Iterable[str]], n: int, parse) -> list:
    names = [value] * n if isinstance(value, str) else list(value)
    if len(names) != n:
        raise _core.ConfigError(f"{name} has {len(names)} entries, expected {n} (one per axis)")
    return [parse(str(v)) for v in names]


def _params(kp, ki, kd, *, dt, n, b, c, tf, N, derivative, derivative_window, anti_windup, tt,
            integral_limits, output_limits, output_rate_limit, deadband, wrap, compat):
    per_axis = [kp, ki, kd, b, c, tf, N, tt, output_rate_limit, deadband, wrap,
                None if isinstance(derivative, str) else derivative,
                None if isinstance(anti_windup, str) else anti_windup]
    for pair in (integral_limits, output_limits):
        if pair is not None and not isinstance(pair, str):
            per_axis.extend(pair)
    lengths = {m for m in map(_length, per_axis) if m is not None}
    if n is not None:
        lengths.add(int(n))
    if len(lengths) > 1:
        raise _core.ConfigError(f"options give different numbers of axes: {sorted(lengths)}")
    n = lengths.pop() if lengths else 1
    if n < 1:
        raise _core.ConfigError(f"n = {n}: a Pid needs at least one axis")
    if tf is not None and N is not None:
        raise _core.ConfigError("give tf (derivative filter time constant) or N (tf = Td/N), not both")
    if derivative is None:
        derivative = "moving_average" if derivative_window is not None else "filtered"

    p = _core.PidParams.parallel(dt, _axes("kp", kp, n), _axes("ki", ki, n), _axes("kd", kd, n))
    p.b = _axes("b", b, n)
    p.c = _axes("c", c, n)
    p.tf_s = _axes("tf", tf, n)
    p.n_filter = _axes("N", N, n)
    p.derivative = _modes("derivative", derivative, n, _core.parse_derivative_mode)
    if derivative_window is not None:
        if _core.DerivativeMode.moving_average not in p.derivative:
            raise _core.ConfigError("derivative_window is only used with derivative='moving_average'")
        if int(derivative_window) != derivative_window:
            raise _core.ConfigError(f"derivative_window = {derivative_window!r}: expected an integer")
        p.derivative_window = int(derivative_window)
    p.anti_windup = _modes("anti_windup", anti_windup, n, _core.parse_anti_windup)
    p.tt_s = _axes("tt", tt, n)
    p.integral_min, p.integral_max = _limits("integral_limits", integral_limits, n)
    p.output_min, p.output_max = _limits("output_limits", output_limits, n)
    p.output_rate_limit = _axes("output_rate_limit", output_rate_limit, n, math.inf)
    p.deadband = _axes("deadband", deadband, n)
    p.wrap = np.broadcast_to(np.asarray(wrap, dtype=bool), (n,)).copy()
    p.compat = _core.parse_pid_compat(compat or "")
    return p


class Pid(_core.Pid):
    """Discrete PID over n axes (Astrom & Wittenmark's listing, or simple-pid's arithmetic).

    Parameters (each a scalar for all axes or one value per axis):
        kp, ki, kd: parallel gains.
        dt: sample period [s].
        n: number of axes (default: from the array options, else 1).
        b, c: setpoint weights of P and D (c = 0: derivative on measurement).
        tf: derivative filter time constant [s] (0 = plain difference), or N: tf = Td/N.
        derivative: "filtered" | "moving_average" | "measured" (per axis allowed);
            derivative_window: samples averaged (implies "moving_average"; default 3).
        anti_windup: "none" | "clamp" | "back_calculation"; tt: tracking time [s] (None = auto,
            sqrt(Ti Td), or Ti without D).
        integral_limits, output_limits: (lower, upper), None entries unbounded.
        output_rate_limit: |du/dt| bound [u/s]; deadband: dead zone on r - y;
        wrap: errors wrapped to [-pi, pi] (continuous joints).
        compat: None or "simple_pid" (outputs equal simple-pid's PID(..)(y, dt=dt)).
    """

    def __init__(self, kp: ArrayLike, ki: ArrayLike = 0.0, kd: ArrayLike = 0.0, *, dt: float,
                 n: Optional[int] = None, b: ArrayLike = 1.0, c: ArrayLike = 0.0,
                 tf: Optional[ArrayLike] = None, N: Optional[ArrayLike] = None,
                 derivative: Union[str, Sequence[str], None] = None,
                 derivative_window: Optional[int] = None,
                 anti_windup: Union[str, Sequence[str]] = "none", tt: Optional[ArrayLike] = None,
                 integral_limits: Limits = None, output_limits: Limits = None,
                 output_rate_limit: Optional[ArrayLike] = None, deadband: ArrayLike = 0.0,
                 wrap: Union[bool, Sequence[bool]] = False, compat: Optional[str] = None) -> None:
        super().__init__(_params(
            kp, ki, kd, dt=dt, n=n, b=b, c=c, tf=tf, N=N, derivative=derivative,
            derivative_window=derivative_window, anti_windup=anti_windup, tt=tt,
            integral_limits=integral_limits, output_limits=output_limits,
            output_rate_limit=output_rate_limit, deadband=deadband, wrap=wrap, compat=compat))

    @classmethod
    def from_standard(cls, K: ArrayLike, Ti: ArrayLike, Td: ArrayLike = 0.0, *, dt: float,
                      n: Optional[int] = None, **options: Any) -> "Pid":
        """Standard form K (1 + 1/(Ti s) + Td s): kp = K, ki = K/Ti (Ti = inf: none), kd = K Td."""
        K_, Ti_, Td_ = (np.asarray(v, dtype=np.float64) for v in (K, Ti, Td))
        if np.any(~(Ti_ > 0)):
            raise _core.ConfigError(f"Ti = {Ti!r}: expected > 0 s (inf = no integral action)")
        if np.any(~np.isfinite(Td_)) or np.any(Td_ < 0):
            raise _core.ConfigError(f"Td = {Td!r}: expected a finite value >= 0 s")
        ki = np.where(np.isinf(Ti_), 0.0, K_ / Ti_)
        return cls(K_, ki, K_ * Td_, dt=dt, n=n, **options)

    def set_gains(self, kp: Optional[ArrayLike] = None, ki: Optional[ArrayLike] = None,
                  kd: Optional[ArrayLike] = None) -> None:
        """New parallel gains (None keeps a gain); the output does not step."""
        n = self.n
        super().set_gains(_axes("kp", self.kp if kp is None else kp, n),
                          _axes("ki", self.ki if ki is None else ki, n),
                          _axes("kd", self.kd if kd is None else kd, n))

    def set_manual(self, u: ArrayLike) -> None:
        """Manual mode with output u (scalar for all axes or one per axis)."""
        super().set_manual(_axes("u", u, self.n))

    @property
    def components(self) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(P, I, D) of the last step; I is already advanced for the next sample."""
        return self.proportional, self.integral, self.derivative

    def __repr__(self) -> str:
        compat = _core.PidCompat(self.params.compat).name
        return (f"Pid(kp={self.kp.tolist()}, ki={self.ki.tolist()}, kd={self.kd.tolist()}, "
                f"dt={self.dt}, n={self.n}, compat={compat!r})")
