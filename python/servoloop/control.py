"""Control toolkit: the PID of servoloop's C++ core (``servoloop::control::Pid``).

``Pid(kp, ki=0, kd=0, *, dt_s, ...)`` takes every option, spelled as the C++ ``PidParams``
field, as a scalar (all axes) or an array with one entry per axis; ``update(r, y,
feedforward=..., velocity=...)`` runs the C++ step directly, floats in and out for one axis,
numpy arrays of length ``size`` for more. docs/pid.md explains the equations and each option.
"""

from __future__ import annotations

import math
import warnings
from typing import Any, Iterable, Optional, Sequence, Tuple, Union

import numpy as np

from . import _core

__all__ = ["Pid", "PidParams", "DerivativeMode", "AntiWindup", "PidCompat"]

PidParams = _core.PidParams
DerivativeMode = _core.DerivativeMode
AntiWindup = _core.AntiWindup
PidCompat = _core.PidCompat

ArrayLike = Union[float, Sequence[float], np.ndarray]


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


def _modes(name: str, value: Union[str, Iterable[str]], n: int, parse) -> list:
    names = [value] * n if isinstance(value, str) else list(value)
    if len(names) != n:
        raise _core.ConfigError(f"{name} has {len(names)} entries, expected {n} (one per axis)")
    return [parse(str(v)) for v in names]


# Keywords renamed to the C++ PidParams spelling; the old ones still work and warn.
_RENAMED = {"dt": "dt_s", "n": "size", "tf": "tf_s", "N": "n_filter", "tt": "tt_s"}
_RENAMED_PAIRS = {"integral_limits": ("integral_min", "integral_max"),
                  "output_limits": ("output_min", "output_max")}


def _renamed(options: dict, given: dict, stacklevel: int) -> None:
    """Move deprecated keywords in `given` to their C++ spelling in `options` (with a warning)."""
    for old, value in given.items():
        if old in _RENAMED:
            new_names: Tuple[str, ...] = (_RENAMED[old],)
            values: Tuple[Any, ...] = (value,)
        elif old in _RENAMED_PAIRS:
            new_names = _RENAMED_PAIRS[old]
            if value is None:
                values = (None, None)
            else:
                try:
                    values = tuple(value)
                except TypeError as exc:
                    raise _core.ConfigError(f"{old} = {value!r}: expected (lower, upper) or None") from exc
                if len(values) != 2:
                    raise _core.ConfigError(f"{old} = {value!r}: expected (lower, upper) or None")
        else:
            raise TypeError(f"Pid() got an unexpected keyword argument {old!r}")
        warnings.warn(f"Pid({old}=...) is deprecated: use {' and '.join(n + '=' for n in new_names)}"
                      " (the C++ PidParams field names, docs/pid.md)",
                      DeprecationWarning, stacklevel=stacklevel)
        for new, v in zip(new_names, values):
            if options.get(new) is not None:
                raise _core.ConfigError(f"give {new} or its deprecated spelling {old}, not both")
            options[new] = v


def _params(kp, ki, kd, *, dt_s, size, b, c, tf_s, n_filter, derivative, derivative_window,
            anti_windup, tt_s, integral_min, integral_max, output_min, output_max,
            output_rate_limit, deadband, wrap, compat):
    if dt_s is None:
        raise TypeError("Pid() missing the keyword argument dt_s (sample period [s])")
    per_axis = [kp, ki, kd, b, c, tf_s, n_filter, tt_s, integral_min, integral_max, output_min,
                output_max, output_rate_limit, deadband, wrap,
                None if isinstance(derivative, str) else derivative,
                None if isinstance(anti_windup, str) else anti_windup]
    lengths = {m for m in map(_length, per_axis) if m is not None}
    if size is not None:
        lengths.add(int(size))
    if len(lengths) > 1:
        raise _core.ConfigError(f"options give different numbers of axes: {sorted(lengths)}")
    n = lengths.pop() if lengths else 1
    if n < 1:
        raise _core.ConfigError(f"size = {n}: a Pid needs at least one axis")
    if tf_s is not None and n_filter is not None:
        raise _core.ConfigError("give tf_s (derivative filter time constant) or n_filter "
                                "(tf = Td/N), not both")
    if derivative is None:
        derivative = "moving_average" if derivative_window is not None else "filtered"

    p = _core.PidParams.parallel(dt_s, _axes("kp", kp, n), _axes("ki", ki, n), _axes("kd", kd, n))
    p.b = _axes("b", b, n)
    p.c = _axes("c", c, n)
    p.tf_s = _axes("tf_s", tf_s, n)
    p.n_filter = _axes("n_filter", n_filter, n)
    p.derivative = _modes("derivative", derivative, n, _core.parse_derivative_mode)
    if derivative_window is not None:
        if _core.DerivativeMode.moving_average not in p.derivative:
            raise _core.ConfigError("derivative_window is only used with derivative='moving_average'")
        if int(derivative_window) != derivative_window:
            raise _core.ConfigError(f"derivative_window = {derivative_window!r}: expected an integer")
        p.derivative_window = int(derivative_window)
    p.anti_windup = _modes("anti_windup", anti_windup, n, _core.parse_anti_windup)
    p.tt_s = _axes("tt_s", tt_s, n)
    p.integral_min = _axes("integral_min", integral_min, n, -math.inf)
    p.integral_max = _axes("integral_max", integral_max, n, math.inf)
    p.output_min = _axes("output_min", output_min, n, -math.inf)
    p.output_max = _axes("output_max", output_max, n, math.inf)
    p.output_rate_limit = _axes("output_rate_limit", output_rate_limit, n, math.inf)
    p.deadband = _axes("deadband", deadband, n)
    p.wrap = np.broadcast_to(np.asarray(wrap, dtype=bool), (n,)).copy()
    p.compat = _core.parse_pid_compat(compat or "")
    return p


class Pid(_core.Pid):
    """Discrete PID over `size` axes (Astrom & Wittenmark's listing, or simple-pid's arithmetic).

    Keywords are the C++ ``PidParams`` field names; each option is a scalar for all axes or one
    value per axis:
        kp, ki, kd: parallel gains.
        dt_s: sample period [s] (required).
        size: number of axes (default: from the array options, else 1).
        b, c: setpoint weights of P and D (c = 0: derivative on measurement).
        tf_s: derivative filter time constant [s] (0 = plain difference), or n_filter: N in
            Tf = Td/N.
        derivative: "filtered" | "moving_average" | "measured" (per axis allowed);
            derivative_window: samples averaged (implies "moving_average"; default 3).
        anti_windup: "none" | "clamp" | "back_calculation"; tt_s: tracking time [s] (None = auto,
            sqrt(Ti Td), or Ti without D).
        integral_min, integral_max, output_min, output_max: bounds of I and u (None: unbounded).
        output_rate_limit: |du/dt| bound [u/s]; deadband: dead zone on r - y;
        wrap: errors wrapped to [-pi, pi] (continuous joints).
        compat: None or "simple_pid" (outputs equal simple-pid's PID(..)(y, dt=dt_s)).
    The spellings of servoloop 0.1.0 (dt, n, tf, N, tt, integral_limits=(lo, hi), output_limits=(lo, hi))
    still work and raise a DeprecationWarning.
    """

    def __init__(self, kp: ArrayLike, ki: ArrayLike = 0.0, kd: ArrayLike = 0.0, *,
                 dt_s: Optional[float] = None, size: Optional[int] = None, b: ArrayLike = 1.0,
                 c: ArrayLike = 0.0, tf_s: Optional[ArrayLike] = None,
                 n_filter: Optional[ArrayLike] = None,
                 derivative: Union[str, Sequence[str], None] = None,
                 derivative_window: Optional[int] = None,
                 anti_windup: Union[str, Sequence[str]] = "none", tt_s: Optional[ArrayLike] = None,
                 integral_min: Optional[ArrayLike] = None, integral_max: Optional[ArrayLike] = None,
                 output_min: Optional[ArrayLike] = None, output_max: Optional[ArrayLike] = None,
                 output_rate_limit: Optional[ArrayLike] = None, deadband: ArrayLike = 0.0,
                 wrap: Union[bool, Sequence[bool]] = False, compat: Optional[str] = None,
                 **deprecated: Any) -> None:
        options = dict(dt_s=dt_s, size=size, b=b, c=c, tf_s=tf_s, n_filter=n_filter,
                       derivative=derivative, derivative_window=derivative_window,
                       anti_windup=anti_windup, tt_s=tt_s, integral_min=integral_min,
                       integral_max=integral_max, output_min=output_min, output_max=output_max,
                       output_rate_limit=output_rate_limit, deadband=deadband, wrap=wrap,
                       compat=compat)
        _renamed(options, deprecated, stacklevel=3)
        super().__init__(_params(kp, ki, kd, **options))

    @classmethod
    def from_standard(cls, K: ArrayLike, Ti: ArrayLike, Td: ArrayLike = 0.0, **options: Any) -> "Pid":
        """Standard form K (1 + 1/(Ti s) + Td s): kp = K, ki = K/Ti (Ti = inf: none), kd = K Td.

        The other keywords are Pid's (dt_s required, n_filter for Tf = Td/N, ...)."""
        K_, Ti_, Td_ = (np.asarray(v, dtype=np.float64) for v in (K, Ti, Td))
        if np.any(~(Ti_ > 0)):
            raise _core.ConfigError(f"Ti = {Ti!r}: expected > 0 s (inf = no integral action)")
        if np.any(~np.isfinite(Td_)) or np.any(Td_ < 0):
            raise _core.ConfigError(f"Td = {Td!r}: expected a finite value >= 0 s")
        current = {k: v for k, v in options.items() if k not in _RENAMED and k not in _RENAMED_PAIRS}
        _renamed(current, {k: v for k, v in options.items() if k not in current}, stacklevel=3)
        ki = np.where(np.isinf(Ti_), 0.0, K_ / Ti_)
        return cls(K_, ki, K_ * Td_, **current)

    def set_gains(self, kp: Optional[ArrayLike] = None, ki: Optional[ArrayLike] = None,
                  kd: Optional[ArrayLike] = None) -> None:
        """New parallel gains (None keeps a gain); the output does not step."""
        n = self.size
        super().set_gains(_axes("kp", self.kp if kp is None else kp, n),
                          _axes("ki", self.ki if ki is None else ki, n),
                          _axes("kd", self.kd if kd is None else kd, n))

    def set_manual(self, u: ArrayLike) -> None:
        """Manual mode with output u (scalar for all axes or one per axis)."""
        super().set_manual(_axes("u", u, self.size))

    @property
    def components(self) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(P, I, D) of the last step; I is already advanced for the next sample."""
        return self.proportional, self.integral, self.derivative

    def __repr__(self) -> str:
        compat = _core.PidCompat(self.params.compat).name
        return (f"Pid(kp={self.kp.tolist()}, ki={self.ki.tolist()}, kd={self.kd.tolist()}, "
                f"dt_s={self.dt_s}, size={self.size}, compat={compat!r})")
