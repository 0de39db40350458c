"""servoloop.lti observers against python-control/SciPy gains and closed forms."""
import math

import numpy as np
import pytest

control = pytest.importorskip("control")
scipy_linalg = pytest.importorskip("scipy.linalg")

import servoloop.lti as sl


def test_scalar_kalman_gains_one_half_three_fifths_eight_thirteenths():
    one = np.eye(1)
    kf = sl.KalmanFilter(one, one, one, one, one, np.zeros(1), one)
    gains = []
    for _ in range(4):
        assert kf.update(np.array([1.0]))
        gains.append(kf.K[0, 0])
        kf.predict(np.zeros(1))
    np.testing.assert_allclose(gains, [1 / 2, 3 / 5, 8 / 13, 21 / 34], rtol=1e-15)


def test_kalman_converges_to_python_control_dlqe():
    rng = np.random.default_rng(5)
    T = 0.01
    A = np.array([[1, T], [0, 1]])
    B = np.array([[T * T / 2], [T]])
    C = np.array([[1.0, 0.0]])
    G = B
    QN, RN = np.array([[4.0]]), np.array([[1e-4]])
    Q = G @ QN @ G.T
    kf = sl.KalmanFilter(A, B, C, Q, RN, np.zeros(2), np.eye(2))
    for _ in range(3000):
        kf.update(rng.standard_normal(1) * 0.01)
        kf.predict(np.zeros(1))
    L, P, _ = control.dlqe(A, G, C, QN, RN)  # predictor gain, a-priori P
    np.testing.assert_allclose(kf.P, P, rtol=1e-8)
    M, _, _ = sl.dlqe(A, G, C, QN, RN, gain="filter")
    kf.update(np.zeros(1))
    np.testing.assert_allclose(kf.K, M, rtol=1e-8)
    np.testing.assert_allclose(A @ kf.K, L, rtol=1e-8)


def test_python_ekf_on_a_linear_model_reproduces_the_kalman_filter():
    T = 0.02
    A = np.array([[1, T], [-0.3 * T, 1 - 0.1 * T]])
    B = np.array([[0], [T]])
    C = np.array([[1.0, 0.0]])
    Q, R = 1e-3 * np.eye(2), np.array([[0.05]])
    x0, P0 = np.array([0.2, -0.1]), 0.5 * np.eye(2)
    kf = sl.KalmanFilter(A, B, C, Q, R, x0, P0)
    ekf = sl.ExtendedKalmanFilter(lambda x, u: A @ x + B @ u, lambda x, u: A,
                                  lambda x: C @ x, lambda x: C, Q, R, x0, P0)
    for k in range(50):
        y = np.array([math.sin(0.1 * k)])
        u = np.array([math.cos(0.07 * k)])
        kf.update(y)
        ekf.update(y)
        kf.predict(u)
        ekf.predict(u)
    np.testing.assert_allclose(ekf.x, kf.x, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(ekf.P, kf.P, rtol=1e-12, atol=1e-15)


def test_ekf_tracks_a_pendulum():
    dt, g = 0.01, 9.81
    f = lambda x, u: np.array([x[0] + dt * x[1], x[1] - dt * g * math.sin(x[0])])
    F = lambda x, u: np.array([[1, dt], [-dt * g * math.cos(x[0]), 1]])
    h = lambda x: np.array([x[0]])
    H = lambda x: np.array([[1.0, 0.0]])
    ekf = sl.ExtendedKalmanFilter(f, F, h, H, 1e-6 * np.eye(2), [[1e-4]], [0.0, 0.0], np.eye(2))
    x = np.array([0.5, 0.0])
    rng = np.random.default_rng(2)
    for _ in range(500):
        ekf.update(h(x) + 0.01 * rng.standard_normal(1))
        ekf.predict([0.0])
        x = f(x, None)
    assert abs(ekf.x[1] - x[1]) < 0.05


def test_alpha_beta_gains_equal_scipy_steady_state_kalman():
    """Kalata's closed form vs the DARE of the white-acceleration model solved by SciPy; the
    measurement noise is the encoder's quantization noise q^2/12."""
    T, sa, q = 1e-3, 50.0, 2 * math.pi / 4096
    p = sl.alpha_beta_gains(T, sa, q)
    A = np.array([[1, T], [0, 1]])
    G = np.array([[T * T / 2], [T]])
    C = np.array([[1.0, 0.0]])
    P = scipy_linalg.solve_discrete_are(A.T, C.T, sa ** 2 * G @ G.T, np.array([[q * q / 12]]))
    M = P @ C.T / (C @ P @ C.T + q * q / 12)
    assert p.alpha == pytest.approx(M[0, 0], rel=1e-9)
    assert p.beta == pytest.approx(M[1, 0] * T, rel=1e-9)


def test_alpha_beta_velocity_from_a_quantized_encoder():
    T, q = 1e-3, 2 * math.pi / 4096
    f = sl.AlphaBetaFilter(sl.alpha_beta_gains(T, 20.0, q))
    w = 2.0  # rad/s
    for k in range(5000):
        f.step(q * math.floor(w * k * T / q))  # what the encoder reports
    assert abs(f.velocity - w) < 0.05
    f.step(float("nan"))
    assert f.rejected == 1


def test_disturbance_observer_estimates_load_torque():
    J, b, T, load = 0.02, 0.01, 1e-3, 0.35
    dob = sl.DisturbanceObserver(J, b, T, 60.0)
    plant = sl.c2d(sl.ss([[0, 1], [0, -b / J]], [[0, 0], [1 / J, -1 / J]]), T)
    x = np.zeros(2)
    for k in range(3000):
        tau = 0.5 * math.sin(2.0 * k * T)
        dob.step(tau, x[0])
        x = plant.A @ x + plant.B @ np.array([tau, load])
    assert dob.load_torque == pytest.approx(load, abs=1e-6)


def test_luenberger_with_placed_observer_poles():
    A, B, C = np.array([[1, 0.1], [0, 1]]), np.array([[0.005], [0.1]]), np.array([[1.0, 0]])
    L = sl.acker(A.T, C.T, [0.5, 0.6]).T  # observer gain by duality
    np.testing.assert_allclose(np.sort(np.linalg.eigvals(A - L @ C).real), [0.5, 0.6], atol=1e-12)
    obs = sl.Luenberger(A, B, C, L)
    x = np.array([1.0, -0.5])
    u = np.array([0.3])
    for _ in range(100):
        obs.step(u, C @ x)
        x = A @ x + B @ u
    np.testing.assert_allclose(obs.x, x, atol=1e-9)
    assert not obs.step(u, np.zeros(2))
    assert obs.rejected == 1


def test_steady_state_kalman_from_noise():
    one = np.eye(1)
    f = sl.SteadyStateKalmanFilter.from_noise(one, one, one, one, one, one)
    assert f.M[0, 0] == pytest.approx(2 / (1 + math.sqrt(5)), rel=1e-15)
