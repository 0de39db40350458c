"""compat="simple_pid" against the real simple-pid package (the peer), over long closed-loop runs.

simple-pid uses wall-clock time by default; every call here passes dt explicitly and
sample_time=None, so both controllers see exactly the same sample sequence.
"""

import math

import numpy as np
import pytest

simple_pid = pytest.importorskip("simple_pid")

from servoloop.control import Pid  # noqa: E402

H = 0.01
TOL = 1e-12


def plant_run(ours, theirs, steps=100_000, seed=1, r_of_k=None):
    """Mass-spring-damper driven by both controllers' outputs (each with its own plant)."""
    rng = np.random.default_rng(seed)
    noise = rng.normal(0.0, 0.02, steps)
    r_of_k = r_of_k or (lambda k: math.sin(k * 0.0007) * 3.0 + (1.0 if (k // 3000) % 2 else -1.0))
    x = np.zeros(2)  # position, velocity of the plant seen by ours; the reference follows theirs
    x_ref = np.zeros(2)
    worst = 0.0
    for k in range(steps):
        r = r_of_k(k)
        y = x[0] + noise[k]
        y_ref = x_ref[0] + noise[k]
        theirs.setpoint = r
        u_ref = theirs(y_ref, dt=H)
        u = ours.update(r, y)
        worst = max(worst, abs(u - u_ref))
        for state, command in ((x, u), (x_ref, u_ref)):
            acc = command - 0.5 * state[1] - 2.0 * state[0]
            state[1] += H * acc
            state[0] += H * state[1]
    return worst


@pytest.mark.parametrize("on_measurement", [True, False])
@pytest.mark.parametrize("limits", [(None, None), (-2.0, 2.0), (None, 1.5), (-0.5, None)])
def test_matches_simple_pid_over_a_long_run(on_measurement, limits):
    kp, ki, kd = 4.0, 3.0, 0.15
    theirs = simple_pid.PID(kp, ki, kd, sample_time=None, output_limits=limits,
                            differential_on_measurement=on_measurement)
    ours = Pid(kp, ki, kd, dt_s=H, c=0.0 if on_measurement else 1.0, output_min=limits[0],
               output_max=limits[1], compat="simple_pid")
    worst = plant_run(ours, theirs)
    assert worst <= TOL, f"max |u - u_simple_pid| = {worst:.3e}"


def test_starting_output_reset_tunings_and_auto_mode():
    limits = (-3.0, 3.0)
    theirs = simple_pid.PID(2.0, 5.0, 0.05, sample_time=None, output_limits=limits,
                            starting_output=0.4)
    ours = Pid(2.0, 5.0, 0.05, dt_s=H, output_min=limits[0], output_max=limits[1], compat="simple_pid")
    ours.set_manual(0.4)  # simple-pid's starting_output is set_auto_mode(True, 0.4) at start
    ours.set_auto()
    rng = np.random.default_rng(3)
    worst = 0.0
    for k in range(60_000):
        r = 1.0 if (k // 700) % 2 else -0.5
        y = float(rng.normal(0.0, 0.5))
        if k == 10_000:
            theirs.reset()
            ours.reset()
        if k == 20_000:
            theirs.tunings = (7.0, 1.0, 0.2)  # simple-pid switches gains as they are
            ours.set_gains(kp=7.0, ki=1.0, kd=0.2)
        manual = 30_000 <= k < 31_000
        if k == 30_000:
            theirs.auto_mode = False
            ours.set_manual(1.25)
        if k == 31_000:
            theirs.set_auto_mode(True, last_output=1.25)
            ours.set_auto()
        theirs.setpoint = r
        u_ref = theirs(y, dt=H)
        u = ours.update(r, y)
        if manual:
            assert u == 1.25  # ours returns the manual output; simple-pid its last one
        else:
            worst = max(worst, abs(u - u_ref))
    assert worst <= TOL, f"max |u - u_simple_pid| = {worst:.3e}"


def test_wrap_is_simple_pids_error_map():
    theirs = simple_pid.PID(3.0, 1.0, 0.02, sample_time=None, output_limits=(-5.0, 5.0),
                            error_map=lambda e: math.remainder(e, 2.0 * math.pi))
    ours = Pid(3.0, 1.0, 0.02, dt_s=H, output_min=-5.0, output_max=5.0, wrap=True, compat="simple_pid")
    worst = plant_run(ours, theirs, steps=50_000, seed=5,
                      r_of_k=lambda k: math.remainder(k * 0.003, 2.0 * math.pi))
    assert worst <= TOL


def test_twelve_axes_match_twelve_simple_pids():
    rng = np.random.default_rng(11)
    kp, ki, kd = rng.uniform(0.5, 5.0, 12), rng.uniform(0.0, 3.0, 12), rng.uniform(0.0, 0.2, 12)
    theirs = [simple_pid.PID(kp[i], ki[i], kd[i], sample_time=None, output_limits=(-1.0, 1.0))
              for i in range(12)]
    ours = Pid(kp, ki, kd, dt_s=H, output_min=-1.0, output_max=1.0, compat="simple_pid")
    worst = 0.0
    for _ in range(5_000):
        r = rng.normal(0.0, 1.0, 12)
        y = rng.normal(0.0, 1.0, 12)
        u = ours.update(r, y)
        for i, pid in enumerate(theirs):
            pid.setpoint = r[i]
            worst = max(worst, abs(u[i] - pid(y[i], dt=H)))
    assert worst <= TOL


def test_options_simple_pid_does_not_have_are_rejected():
    from servoloop import ConfigError

    with pytest.raises(ConfigError, match="simple_pid"):
        Pid(1.0, dt_s=H, tf_s=0.1, compat="simple_pid")
    with pytest.raises(ConfigError, match="simple_pid"):
        Pid(1.0, dt_s=H, anti_windup="back_calculation", compat="simple_pid")
    with pytest.raises(ConfigError, match="simple_pid"):
        Pid(1.0, dt_s=H, b=0.5, compat="simple_pid")
