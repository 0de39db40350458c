"""servoloop.control.Pid through the bindings: peers (SciPy) for the discretization and the
plant, the literature's anti-windup figures, and the Python API (numpy in/out, errors)."""

import math

import numpy as np
import pytest

from servoloop import ConfigError
from servoloop.control import Pid

signal = pytest.importorskip("scipy.signal")

H = 0.01


def zoh_first_order(h):
    """Exact ZOH of 1/(s+1), computed by SciPy (the peer), as x+ = a x + b u."""
    system = tuple(np.array([[v]]) for v in (-1.0, 1.0, 1.0, 0.0))
    ad, bd, _, _, _ = signal.cont2discrete(system, h, "zoh")
    return float(ad[0, 0]), float(bd[0, 0])


def anti_windup_run(anti_windup, duration=10.0):
    pid = Pid.from_standard(5.0, 0.5, 0.1, n_filter=10, dt_s=H, b=1.0, c=0.0,
                            output_min=-1.2, output_max=1.2, anti_windup=anti_windup)
    a, b = zoh_first_order(H)
    x, ys = 0.0, []
    for _ in range(int(round(duration / H)) + 1):
        ys.append(x)
        x = a * x + b * pid.update(1.0, x)
    ys = np.array(ys)
    outside = np.nonzero(np.abs(ys - 1.0) > 0.02)[0]
    return (ys.max() - 1.0) * 100.0, (outside[-1] + 1) * H


def test_plant_is_the_exact_zoh():
    a, b = zoh_first_order(H)
    assert a == pytest.approx(math.exp(-H), abs=1e-15)
    assert b == pytest.approx(1.0 - math.exp(-H), abs=1e-15)


def test_anti_windup_figures_of_astrom_and_wittenmark():
    overshoot, _ = anti_windup_run("none")
    assert overshoot == pytest.approx(19.0, abs=0.6)
    overshoot, settling = anti_windup_run("back_calculation")
    assert overshoot == pytest.approx(1.1, abs=0.2)
    assert settling < 1.8


def lfilter_pid(kp, ki, kd, tf, b, c, r, y):
    """The listing's controller as transfer functions, filtered by SciPy (no saturation):
    u = kp (b r - y) + ki h z^-1/(1 - z^-1) (r - y) + kd/(tf+h) (1 - z^-1)/(1 - ad z^-1) (c r - y).
    """
    ad = tf / (tf + H)
    bd = kd / (tf + H)
    integral = signal.lfilter([0.0, ki * H], [1.0, -1.0], r - y)
    derivative = signal.lfilter([bd, -bd], [1.0, -ad], c * r - y)
    return kp * (b * r - y) + integral + derivative


@pytest.mark.parametrize("b,c", [(1.0, 0.0), (0.4, 1.0), (0.0, 0.5)])
def test_linear_part_equals_the_transfer_functions(b, c):
    rng = np.random.default_rng(2)
    steps = 20_000
    r = np.cumsum(rng.normal(0, 0.1, steps))
    y = rng.normal(0, 1.0, steps)
    r[0] = y[0] = 0.0  # the transfer functions start from rest; our first sample has no history
    kp, ki, kd, tf = 3.0, 2.0, 0.2, 0.03
    pid = Pid(kp, ki, kd, dt_s=H, tf_s=tf, b=b, c=c)
    ours = np.array([pid.update(float(r[k]), float(y[k])) for k in range(steps)])
    theirs = lfilter_pid(kp, ki, kd, tf, b, c, r, y)
    assert np.max(np.abs(ours - theirs)) < 1e-9 * max(1.0, np.max(np.abs(theirs)))


def test_rising_measurement_gives_negative_d():
    pid = Pid(0.0, 0.0, 1.0, dt_s=H)
    pid.update(0.0, 0.0)
    pid.update(0.0, 0.05)
    _, _, d = pid.components
    assert d[0] == pytest.approx(-1.0 * 0.05 / H)


def test_no_kick_on_first_sample_or_after_reset():
    pid = Pid(0.0, 0.0, 10.0, dt_s=H, c=1.0, tf_s=0.01)
    assert pid.update(5.0, -1.0) == 0.0
    pid.reset()
    assert pid.update(-7.0, 3.0) == 0.0


def test_moving_average_over_three_samples():
    pid = Pid(0.0, 0.0, 1.0, dt_s=H, derivative_window=3, c=1.0)
    y = np.array([0.0, 1.0, 3.0, 6.0, 10.0]) * H  # de/dt = -1, -2, -3, -4
    out = [pid.update(0.0, float(v)) for v in y]
    assert out == pytest.approx([0.0, -1.0, -1.5, -2.0, -3.0])


def test_measured_velocity():
    pid = Pid(1.0, 0.0, 0.5, dt_s=H, derivative="measured")
    assert pid.update(1.0, 0.0, velocity=2.0) == pytest.approx(1.0 - 1.0)
    with pytest.raises(ValueError, match="velocity"):
        pid.update(1.0, 0.0)
    with pytest.raises(ValueError, match="velocity"):
        Pid(1.0, dt_s=H).update(1.0, 0.0, velocity=1.0)


def test_vector_in_vector_out():
    pid = Pid([1.0, 2.0, 3.0], dt_s=H, output_min=-1.0, output_max=[1.0, 5.0, 5.0])
    u = pid.update(np.ones(3), np.zeros(3), feedforward=[0.5, 0.5, 0.5])
    assert isinstance(u, np.ndarray) and u.shape == (3,)
    assert u.tolist() == [1.0, 2.5, 3.5]
    with pytest.raises(ValueError, match="3 axes"):
        pid.update(1.0, 0.0)
    with pytest.raises(ValueError, match="y has 2 entries"):
        pid.update(np.ones(3), np.zeros(2))


def test_nan_holds_the_output_until_reset():
    pid = Pid(2.0, 1.0, dt_s=H)
    u = pid.update(1.0, 0.2)
    assert pid.update(1.0, float("nan")) == u
    assert pid.update(float("inf"), 0.2) == u
    assert pid.fault
    assert pid.update(1.0, 0.2) != u  # valid input: computes again, the flag stays latched
    assert pid.fault
    pid.reset()
    assert not pid.fault


def test_bumpless_gain_change_and_manual_to_auto():
    pid = Pid(2.0, 1.0, 0.1, dt_s=H, tf_s=0.02)
    for k in range(200):
        pid.update(1.0, 0.01 * k)
    before = pid.output[0]
    pid.set_gains(kp=8.0, kd=0.5)
    assert pid.kp[0] == 8.0 and pid.ki[0] == 1.0
    assert abs(pid.update(1.0, 2.0) - before) < 0.15  # a naive switch: 6 * |e| = 6
    pid.set_manual(0.3)
    for _ in range(100):
        assert pid.update(1.0, 0.5) == 0.3
    pid.set_auto()
    assert pid.update(1.0, 0.5) == pytest.approx(0.3, abs=1e-12)
    with pytest.raises(ValueError):
        pid.set_manual(float("nan"))


def test_from_standard():
    pid = Pid.from_standard(5.0, math.inf, 0.1, n_filter=10, dt_s=H, size=2)
    assert pid.size == 2
    assert pid.ki.tolist() == [0.0, 0.0]
    assert pid.kd.tolist() == pytest.approx([0.5, 0.5])
    assert pid.tf_s.tolist() == pytest.approx([0.01, 0.01])
    pid = Pid.from_standard(5.0, 0.5, 0.1, dt_s=H, anti_windup="back_calculation")
    assert pid.tt_s[0] == pytest.approx(math.sqrt(0.5 * 0.1))
    assert Pid.from_standard(2.0, 0.4, dt_s=H).tt_s[0] == pytest.approx(0.4)
    with pytest.raises(ConfigError, match="Ti"):
        Pid.from_standard(1.0, 0.0, dt_s=H)


def test_per_axis_options():
    pid = Pid(1.0, dt_s=H, derivative=["filtered", "measured"], anti_windup=["clamp", "none"],
              wrap=[True, False])
    assert pid.size == 2
    u = pid.update(np.array([math.pi - 0.1, 0.0]), np.array([-math.pi + 0.1, 0.0]),
                   velocity=np.zeros(2))
    assert u[0] == pytest.approx(-0.2)


@pytest.mark.parametrize("kwargs,match", [
    ({"kp": [1.0, 2.0], "ki": [1.0, 2.0, 3.0]}, "different numbers of axes"),
    ({"kp": 1.0, "tf_s": 0.1, "n_filter": 10}, "not both"),
    ({"kp": float("nan")}, "kp"),
    ({"kp": 1.0, "anti_windup": "backcalc"}, "back_calculation"),
    ({"kp": 1.0, "output_min": 2.0, "output_max": 1.0}, "output_min"),
    ({"kp": 1.0, "derivative_window": 0}, "derivative_window"),
    ({"kp": 1.0, "derivative": "filtered", "derivative_window": 3}, "moving_average"),
    ({"kp": 1.0, "compat": "simplepid"}, "simple_pid"),
])
def test_bad_options_are_config_errors(kwargs, match):
    with pytest.raises(ConfigError, match=match):
        Pid(dt_s=H, **kwargs)


# The spellings before the C++ field names: each still builds the same controller, with a
# DeprecationWarning naming the new keyword; giving both spellings is refused.
@pytest.mark.parametrize("old,new", [
    ({"dt": H}, {"dt_s": H}),
    ({"dt_s": H, "n": 3}, {"dt_s": H, "size": 3}),
    ({"dt_s": H, "tf": 0.02}, {"dt_s": H, "tf_s": 0.02}),
    ({"dt_s": H, "N": 8}, {"dt_s": H, "n_filter": 8}),
    ({"dt_s": H, "tt": 0.05, "anti_windup": "back_calculation"},
     {"dt_s": H, "tt_s": 0.05, "anti_windup": "back_calculation"}),
    ({"dt_s": H, "integral_limits": (-0.5, None)}, {"dt_s": H, "integral_min": -0.5}),
    ({"dt_s": H, "output_limits": (None, [1.0, 2.0])}, {"dt_s": H, "output_max": [1.0, 2.0]}),
])
def test_deprecated_keywords_warn_and_mean_the_same(old, new):
    renamed = next(k for k in old if k not in new)
    with pytest.warns(DeprecationWarning, match=rf"Pid\({renamed}=\.\.\.\) is deprecated"):
        before = Pid(2.0, 1.0, 0.1, **old)
    after = Pid(2.0, 1.0, 0.1, **new)
    r, y = np.linspace(0.0, 1.0, before.size), np.zeros(before.size)
    for field in ("dt_s", "tf_s", "n_filter", "tt_s", "integral_min", "integral_max",
                  "output_min", "output_max"):
        assert np.array_equal(getattr(before.params, field), getattr(after.params, field)), field
    for _ in range(50):
        assert np.array_equal(before.update(r, y), after.update(r, y))


def test_deprecated_keywords_in_from_standard_and_both_spellings():
    with pytest.warns(DeprecationWarning, match="n_filter="):
        pid = Pid.from_standard(5.0, 0.5, 0.1, N=10, dt_s=H)
    assert pid.tf_s[0] == pytest.approx(0.01)
    with pytest.warns(DeprecationWarning), pytest.raises(ConfigError, match="not both"):
        Pid(1.0, dt_s=H, dt=H)
    with pytest.raises(TypeError, match="unexpected keyword argument 'tau'"):
        Pid(1.0, dt_s=H, tau=1.0)
    with pytest.raises(TypeError, match="dt_s"):
        Pid(1.0)


def test_deprecated_properties_warn_and_equal_the_new_ones():
    pid = Pid.from_standard(2.0, 0.4, 0.1, n_filter=5, dt_s=H, size=2, anti_windup="back_calculation")
    for old, new in (("n", "size"), ("dt", "dt_s"), ("tf", "tf_s"), ("tt", "tt_s")):
        with pytest.warns(DeprecationWarning, match=f"{old} is deprecated: use {new}"):
            value = getattr(pid, old)
        assert np.array_equal(value, getattr(pid, new)), old


def test_the_number_of_axes_is_size_and_n_filter_is_the_filter():
    # The trap the old names set: n (axes) next to N (filter). Now they cannot be confused.
    pid = Pid(1.0, 0.0, 0.5, dt_s=H, n_filter=10)
    assert pid.size == 1 and pid.tf_s[0] == pytest.approx(0.05)
    assert Pid(1.0, dt_s=H, size=10).size == 10


def test_argument_errors_are_servoloop_errors_and_value_errors():
    from servoloop import Error, _core
    pid = Pid([1.0, 2.0], dt_s=H)
    with pytest.raises(_core.ArgumentError, match="y has 3 entries") as info:
        pid.update(np.zeros(2), np.zeros(3))
    assert isinstance(info.value, Error) and isinstance(info.value, ValueError)
