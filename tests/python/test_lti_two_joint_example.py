"""The control discussion's two-joint robot end to end (docs/lti/two_joint_example.md):
linearize, check controllability, place poles, simulate (linear exact and nonlinear with SciPy)."""
import numpy as np
import pytest

scipy_integrate = pytest.importorskip("scipy.integrate")

import servoloop.lti as sl

M = 1.0  # link "mass" of the discussion's inertia M(theta) = diag(m theta1^2, m theta2^2)


def f(x, u):
    return [x[1], u[0] / (M * x[0] ** 2), x[3], u[1] / (M * x[2] ** 2)]


def test_two_joint_end_to_end():
    x_eq, u_eq = np.array([1.0, 0, 1.0, 0]), np.zeros(2)
    A, B, f0 = sl.linearize(f, x_eq, u_eq)
    np.testing.assert_allclose(f0, 0)
    assert sl.is_controllable(A, B)
    poles = [-2, -2, -3, -3]
    K = sl.place(A, B, poles)
    np.testing.assert_allclose(np.poly(A - B @ K), np.poly(poles), atol=1e-9)
    # Linear closed loop, exact: lsim of (A - B K) from a small offset.
    T = np.linspace(0, 5, 501)
    dx0 = np.array([0.05, 0.0, -0.05, 0.0])
    y, _, x = sl.lsim(sl.ss(A - B @ K, np.zeros((4, 1))), np.zeros((T.size, 1)), T, dx0)
    assert np.abs(x[-1]).max() < 1e-4
    # The nonlinear robot under u = -K (x - x_eq) follows the linear prediction closely.
    sol = scipy_integrate.solve_ivp(lambda t, s: f(s, -K @ (s - x_eq)), (0, 5), x_eq + dx0,
                                    t_eval=T, rtol=1e-10, atol=1e-12)
    err = np.abs(sol.y.T - (x + x_eq)).max()
    assert err < 5e-3
    assert np.abs(sol.y[:, -1] - x_eq).max() < 1e-4
