"""servoloop.lti against python-control and SciPy (peers) and closed forms."""
import math

import numpy as np
import pytest

control = pytest.importorskip("control")
scipy_linalg = pytest.importorskip("scipy.linalg")
import scipy.integrate
import scipy.signal

import servoloop.lti as sl


def sort_eig(z):
    """Eigenvalues in a rounding-proof order (real part to 8 digits, then imaginary part)."""
    z = np.asarray(z, dtype=complex)
    return z[np.lexsort((z.imag, np.round(z.real, 8)))]


def random_system(rng, n, m, p=1):
    A = rng.standard_normal((n, n))
    B = rng.standard_normal((n, m))
    C = rng.standard_normal((p, n))
    return A, B, C


def two_joint(x, u, m=1.0):
    """The discussion's two-joint robot, written with the math module."""
    return [x[1], u[0] / (m * x[0] ** 2), x[3], u[1] / (m * x[2] ** 2)]


# ---------------------------------------------------------------- models and analysis ----
def test_statespace_from_python_control_and_poles():
    g = control.ss([[0, 1], [-2, -3]], [[0], [1]], [[1, 0]], [[0]])
    s = sl.ss(g)
    np.testing.assert_allclose(np.sort_complex(sl.poles(s)), np.sort_complex(g.poles()), atol=1e-14)
    assert sl.is_stable(s) and not sl.is_stable(s, margin=1.0)
    d = sl.ss(control.c2d(g, 0.1))
    assert d.dt == pytest.approx(0.1) and d.isdtime()


def test_problem3_steady_state_error_and_feedforward():
    s = sl.ss([[0, 1], [-2, -3]], [[0], [1]])
    K = np.array([[4.0, 1.0]])
    xd = np.array([1.0, 0.0])
    r = sl.setpoint_response(s, K, xd)
    # Peer: simulate the closed loop with SciPy to steady state.
    Acl = s.A - s.B @ K
    x_ss = np.linalg.solve(Acl, -s.B @ K @ xd)
    np.testing.assert_allclose(r.x_ss, x_ss, atol=1e-14)
    assert abs(r.error[0]) > 0.3
    uff = sl.feedforward(s, xd)
    np.testing.assert_allclose(s.A @ xd + s.B @ uff, 0, atol=1e-14)


def test_equilibrium_nullspace_of_singular_A():
    # Two-joint linearization: positions are free at rest (nullspace span(e1, e3)).
    A, B, _ = sl.linearize(two_joint, [1, 0, 1, 0], [0, 0])
    e = sl.equilibrium(sl.ss(A, B))
    assert e.exists and e.nullspace.shape == (4, 2)
    proj = e.nullspace @ e.nullspace.T
    np.testing.assert_allclose(proj, np.diag([1, 0, 1, 0]), atol=1e-9)


def test_ctrb_obsv_match_python_control():
    rng = np.random.default_rng(1)
    A, B, C = random_system(rng, 5, 2, 2)
    np.testing.assert_allclose(sl.ctrb(A, B), control.ctrb(A, B), rtol=1e-13)
    np.testing.assert_allclose(sl.obsv(A, C), control.obsv(A, C), rtol=1e-13)


def test_diagonal_12_states_where_the_kalman_rank_is_wrong():
    """A = diag(1..12), b = ones is controllable (PBH: every [A - i I, b] has full rank, SciPy's
    SVD shows sigma_min >= 0.05). python-control's ctrb has numerical rank < 12 (its columns grow
    like 12^11), so the usual rank(ctrb) == n test says "uncontrollable": python-control (or
    rather the Kalman-rank test on it) is wrong here, we are right."""
    n = 12
    A = np.diag(np.arange(1.0, n + 1))
    b = np.ones((n, 1))
    kalman_rank = np.linalg.matrix_rank(control.ctrb(A, b))
    assert kalman_rank < n
    pbh = [scipy_linalg.svdvals(np.hstack([A - lam * np.eye(n), b]))[-1] for lam in np.diag(A)]
    assert min(pbh) > 1e-2
    assert sl.is_controllable(A, b)
    assert sl.uncontrollable_modes(A, b).size == 0
    # And with one b entry zeroed, the mode 7 becomes uncontrollable and we find exactly it.
    b[6] = 0
    modes = sl.uncontrollable_modes(A, b)
    np.testing.assert_allclose(modes, [7.0], atol=1e-12)


def test_uncontrollable_modes_of_a_hidden_block():
    rng = np.random.default_rng(4)
    # Block triangular [Ac X; 0 Au] with Au's eigenvalues known, hidden by a random rotation.
    Ac = rng.standard_normal((4, 4))
    Bc = rng.standard_normal((4, 2))
    Au = np.array([[0.5, 2.0], [-2.0, 0.5]])  # eigenvalues 0.5 +- 2j
    A = np.block([[Ac, rng.standard_normal((4, 2))], [np.zeros((2, 4)), Au]])
    B = np.vstack([Bc, np.zeros((2, 2))])
    Qr, _ = np.linalg.qr(rng.standard_normal((6, 6)))
    A2, B2 = Qr @ A @ Qr.T, Qr @ B
    modes = np.sort_complex(sl.uncontrollable_modes(A2, B2))
    np.testing.assert_allclose(modes, np.sort_complex(np.linalg.eigvals(Au)), atol=1e-10)
    assert not sl.is_stabilizable(A2, B2)
    assert sl.is_stabilizable(A2, Qr @ np.vstack([Bc, np.ones((2, 2))]))  # now reachable
    # Observability by duality on the same construction.
    assert not sl.is_detectable(A2.T, B2.T)


# -------------------------------------------------------------------- pole placement ----
def test_acker_matches_python_control():
    A = np.array([[0, 1, 0], [0, 0, 1], [-1, -2, -3.0]])
    B = np.array([[0], [0], [1.0]])
    p = [-1 + 1j, -1 - 1j, -4]
    K = sl.acker(A, B, p)
    # python-control returns a 1-D gain here; ours is 1 x n like place's (and MATLAB's).
    assert K.shape == (1, 3)
    np.testing.assert_allclose(K.ravel(), np.ravel(control.acker(A, B, p)), rtol=1e-12)
    np.testing.assert_allclose(np.poly(A - B @ K), np.poly(p), rtol=1e-12)


@pytest.mark.parametrize("n,m", [(4, 2), (6, 3), (10, 3), (12, 4)])
def test_place_characteristic_polynomial_and_robustness(n, m):
    rng = np.random.default_rng(n * 10 + m)
    A, B, _ = random_system(rng, n, m)
    p = []
    while len(p) < n - 1:
        z = complex(-rng.uniform(0.5, 3), rng.uniform(0.2, 2))
        p += [z, z.conjugate()]
    p = p[:n] if len(p) >= n else p + [-1.5]
    if len(p) < n:
        p.append(-0.9)
    K = sl.place(A, B, p)
    np.testing.assert_allclose(np.poly(A - B @ K), np.poly(p), rtol=1e-7, atol=1e-7)
    # Robustness: the closed-loop eigenvector condition number is within a few times SciPy's.
    Ks = scipy.signal.place_poles(A, B, p).gain_matrix
    cond = np.linalg.cond(np.linalg.eig(A - B @ K)[1])
    cond_s = np.linalg.cond(np.linalg.eig(A - B @ Ks)[1])
    assert cond < 10 * cond_s


def test_place_repeated_poles_on_the_two_joint_model():
    A, B, _ = sl.linearize(two_joint, [1, 0, 1, 0], [0, 0])
    K = sl.place(A, B, [-2, -2, -3, -3])
    np.testing.assert_allclose(np.poly(A - B @ K), np.poly([-2, -2, -3, -3]), atol=1e-9)
    with pytest.raises(sl.DesignError, match="repeated 3 times"):
        sl.place(A, B, [-2, -2, -2, -3])


def test_place_uncontrollable_names_the_mode():
    A = np.diag([1.0, -1.0])
    B = np.array([[0.0], [1.0]])
    with pytest.raises(sl.DesignError, match="mode at 1"):
        sl.acker(A, B, [-1, -2])


# ------------------------------------------------------------------------ Riccati / LQR ----
def test_lqr_double_integrator_closed_form():
    K, S, E = sl.lqr([[0, 1], [0, 0]], [[0], [1]], np.eye(2), [[1]])
    np.testing.assert_allclose(K, [[1, math.sqrt(3)]], atol=1e-14)
    Kc, Sc, Ec = control.lqr([[0, 1], [0, 0]], [[0], [1]], np.eye(2), [[1]])
    np.testing.assert_allclose(K, Kc, atol=1e-13)
    np.testing.assert_allclose(S, Sc, atol=1e-13)


def _stabilizable(rng, n, m, discrete):
    while True:
        A, B, _ = random_system(rng, n, m)
        if discrete:
            A = A / (0.6 * max(abs(np.linalg.eigvals(A))))
        if sl.is_stabilizable(A, B, discrete):
            return A, B


@pytest.mark.parametrize("n", [2, 5, 10, 15, 20])
@pytest.mark.parametrize("m", [1, 3])
def test_care_dare_residuals_no_worse_than_scipy(n, m):
    rng = np.random.default_rng(1000 + 7 * n + m)
    for discrete in (False, True):
        A, B = _stabilizable(rng, n, m, discrete)
        Q = np.eye(n)
        R = np.eye(m)
        if discrete:
            X = sl.dare(A, B, Q, R)[0]
            Xs = scipy_linalg.solve_discrete_are(A, B, Q, R)
            res, res_s = sl.dare_residual(A, B, Q, R, X), sl.dare_residual(A, B, Q, R, Xs)
        else:
            X = sl.care(A, B, Q, R)[0]
            Xs = scipy_linalg.solve_continuous_are(A, B, Q, R)
            res, res_s = sl.care_residual(A, B, Q, R, X), sl.care_residual(A, B, Q, R, Xs)
        # The same residual formula for both; a floor at the rounding level of |X|.
        floor = 1e-13 * max(1.0, np.linalg.norm(X)) * (1 + np.linalg.norm(A)) ** 2
        assert res <= max(res_s, floor), (discrete, res, res_s)
        np.testing.assert_allclose(X, Xs, rtol=1e-6 * np.linalg.cond(Xs), atol=1e-9)


def test_lqr_dlqr_with_cross_term_match_python_control():
    rng = np.random.default_rng(11)
    A, B, _ = random_system(rng, 4, 2)
    Q, R = np.eye(4), np.eye(2)
    N = 0.1 * rng.standard_normal((4, 2))
    for ours, theirs, Ad in ((sl.lqr, control.lqr, A), (sl.dlqr, control.dlqr, 0.4 * A)):
        K, S, E = ours(Ad, B, Q, R, N)
        Kc, Sc, Ec = theirs(Ad, B, Q, R, N)
        np.testing.assert_allclose(K, Kc, rtol=1e-9, atol=1e-11)
        np.testing.assert_allclose(S, Sc, rtol=1e-9, atol=1e-11)
        np.testing.assert_allclose(sort_eig(E), sort_eig(Ec), rtol=1e-9)


def test_lqr_system_form_and_integral_action():
    sys = control.ss([[0, 1], [0, 0]], [[0], [1]], [[1, 0]], [[0]])
    Q = np.diag([1.0, 1.0, 1.0])
    C_int = np.array([[1.0, 0.0]])
    K, S, E = sl.lqr(sys, Q, [[1]], integral_action=C_int)
    Kc, Sc, Ec = control.lqr(sys, Q, [[1]], integral_action=C_int)
    np.testing.assert_allclose(K, Kc, rtol=1e-10)


def test_dlqr_integral_action_matches_python_control():
    sys = control.ss([[1, 0.1], [0, 1]], [[0.005], [0.1]], [[1, 0]], [[0]], 0.1)
    C_int = np.array([[1.0, 0.0]])
    K, _, _ = sl.dlqr(sys, np.eye(3), [[1]], integral_action=C_int)
    Kc, _, _ = control.dlqr(sys, np.eye(3), [[1]], integral_action=C_int)
    np.testing.assert_allclose(K, Kc, rtol=1e-10)


def test_unstabilizable_raises_naming_the_eigenvalue():
    A = np.diag([1.5, -1.0])
    B = np.array([[0.0], [1.0]])
    with pytest.raises(sl.DesignError, match="1.5"):
        sl.lqr(A, B, np.eye(2), [[1]])
    with pytest.raises(sl.DesignError, match="1.25"):
        sl.dlqr(np.diag([1.25, 0.5]), B, np.eye(2), [[1]])


def test_lqe_dlqe_match_python_control_and_matlab_filter_gain():
    rng = np.random.default_rng(12)
    A, G, C = random_system(rng, 4, 2, 2)
    QN, RN = np.eye(2), 0.5 * np.eye(2)
    L, P, E = sl.lqe(A, G, C, QN, RN)
    Lc, Pc, Ec = control.lqe(A, G, C, QN, RN)
    np.testing.assert_allclose(L, Lc, rtol=1e-9, atol=1e-11)
    np.testing.assert_allclose(P, Pc, rtol=1e-9, atol=1e-11)
    Ad = 0.5 * A
    L, P, E = sl.dlqe(Ad, G, C, QN, RN)
    Lc, Pc, Ec = control.dlqe(Ad, G, C, QN, RN)
    np.testing.assert_allclose(L, Lc, rtol=1e-9, atol=1e-11)
    np.testing.assert_allclose(P, Pc, rtol=1e-9, atol=1e-11)
    M, Pm, _ = sl.dlqe(Ad, G, C, QN, RN, gain="filter")
    np.testing.assert_allclose(M, Pc @ C.T @ np.linalg.inv(C @ Pc @ C.T + RN), rtol=1e-9)
    np.testing.assert_allclose(Ad @ M, L, rtol=1e-9, atol=1e-12)


def test_lyap_dlyap_match_scipy():
    rng = np.random.default_rng(13)
    A = rng.standard_normal((6, 6)) - 4 * np.eye(6)
    Q = np.eye(6)
    np.testing.assert_allclose(sl.lyap(A, Q), scipy_linalg.solve_continuous_lyapunov(A, -Q), rtol=1e-10)
    Ad = A / (1.2 * max(abs(np.linalg.eigvals(A))))
    np.testing.assert_allclose(sl.dlyap(Ad, Q), scipy_linalg.solve_discrete_lyapunov(Ad, Q), rtol=1e-10)


# ------------------------------------------------------------------------ discretization ----
@pytest.mark.parametrize("method,scipy_method", [("zoh", "zoh"), ("foh", "foh"), ("tustin", "bilinear"),
                                                 ("euler", "euler"), ("backward_diff", "backward_diff")])
def test_c2d_matches_scipy(method, scipy_method):
    rng = np.random.default_rng(21)
    A, B, C = random_system(rng, 5, 2, 2)
    D = rng.standard_normal((2, 2))
    d = sl.c2d(sl.ss(A, B, C, D), 0.05, method)
    Ad, Bd, Cd, Dd, _ = scipy.signal.cont2discrete((A, B, C, D), 0.05, method=scipy_method)
    for ours, theirs in ((d.A, Ad), (d.B, Bd), (d.C, Cd), (d.D, Dd)):
        np.testing.assert_allclose(ours, theirs, rtol=1e-11, atol=1e-13)


def test_c2d_tustin_prewarp_matches_python_control():
    sys = control.ss([[0, 1], [-100, -2]], [[0], [100]], [[1, 0]], [[0]])
    d = sl.c2d(sys, 0.02, "tustin", prewarp_frequency=10.0)
    dc = control.sample_system(sys, 0.02, method="tustin", prewarp_frequency=10.0)
    np.testing.assert_allclose(d.A, dc.A, rtol=1e-12)
    np.testing.assert_allclose(d.B, dc.B, rtol=1e-12)
    # At the prewarp frequency the discrete response equals the continuous one.
    w, T = 10.0, 0.02
    Hc = (sys.C @ np.linalg.solve(1j * w * np.eye(2) - sys.A, sys.B) + sys.D)[0, 0]
    z = np.exp(1j * w * T)
    Hd = (d.C @ np.linalg.solve(z * np.eye(2) - d.A, d.B) + d.D)[0, 0]
    assert abs(Hd - Hc) < 1e-10 * abs(Hc)


def test_van_loan_matches_quadrature():
    A = np.array([[0, 1], [-4, -0.4]])
    Qc = np.array([[0.0, 0.0], [0.0, 2.0]])
    T = 0.3
    Ad, Qd = sl.van_loan(A, Qc, T)
    integral, _ = scipy.integrate.quad_vec(
        lambda s: scipy_linalg.expm(A * s) @ Qc @ scipy_linalg.expm(A * s).T, 0, T, epsabs=1e-14)
    np.testing.assert_allclose(Qd, integral, rtol=1e-10, atol=1e-14)
    np.testing.assert_allclose(Ad, scipy_linalg.expm(A * T), rtol=1e-13)


# ------------------------------------------------------------------------- linearization ----
def test_linearize_two_joint_example_and_controllability():
    A, B, f0 = sl.linearize(two_joint, [1, 0, 1, 0], [0, 0])
    A_ref = np.array([[0, 1, 0, 0], [0, 0, 0, 0], [0, 0, 0, 1], [0, 0, 0, 0.0]])
    B_ref = np.array([[0, 0], [1, 0], [0, 0], [0, 1.0]])
    np.testing.assert_allclose(A, A_ref, atol=1e-9)
    np.testing.assert_allclose(B, B_ref, atol=1e-9)
    np.testing.assert_allclose(f0, 0, atol=0)
    assert sl.is_controllable(A, B)


def test_linearize_is_accurate_to_1e9_where_forward_differences_are_not():
    """Away from rest the Jacobian has -2u/(m theta^3) terms; with the math module in f.
    python-control's linearize (forward differences, eps=1e-6) is good to about 1e-6 here."""
    m = 2.5
    x0 = np.array([0.7, 0.3, 1.9, -0.2])
    u0 = np.array([0.4, -1.1])

    def f(x, u):
        return [x[1], u[0] / (m * x[0] ** 2) + math.sin(x[1]), x[3], u[1] / (m * x[2] ** 2)]

    A, B, f0 = sl.linearize(f, x0, u0)
    A_ref = np.zeros((4, 4))
    A_ref[0, 1] = A_ref[2, 3] = 1
    A_ref[1, 0] = -2 * u0[0] / (m * x0[0] ** 3)
    A_ref[1, 1] = math.cos(x0[1])
    A_ref[3, 2] = -2 * u0[1] / (m * x0[2] ** 3)
    B_ref = np.zeros((4, 2))
    B_ref[1, 0] = 1 / (m * x0[0] ** 2)
    B_ref[3, 1] = 1 / (m * x0[2] ** 2)
    err = max(np.abs(A - A_ref).max(), np.abs(B - B_ref).max())
    assert err < 1e-9
    nl = control.nlsys(lambda t, x, u, params: np.array(f(x, u)), None, inputs=2, states=4)
    lin = control.linearize(nl, x0, u0)
    err_pc = max(np.abs(lin.A - A_ref).max(), np.abs(lin.B - B_ref).max())
    assert err_pc > 100 * err  # the reason this function exists


def test_linearize_checks_output_size():
    with pytest.raises(ValueError, match="must return 2 entries"):
        sl.linearize(lambda x, u: [x[0]], [0, 0], [0])


# ------------------------------------------------------------------------ time responses ----
def test_lsim_matches_scipy_zoh():
    rng = np.random.default_rng(31)
    A, B, C = random_system(rng, 4, 2, 2)
    A -= 3 * np.eye(4)
    T = np.linspace(0, 3, 301)
    U = np.column_stack([np.sin(T), np.sign(np.cos(3 * T))])
    x0 = rng.standard_normal(4)
    y, T_out, x = sl.lsim(sl.ss(A, B, C), U, T, x0)
    _, ys, xs = scipy.signal.lsim((A, B, C, np.zeros((2, 2))), U, T, X0=x0, interp=False)
    np.testing.assert_array_equal(T_out, T)
    np.testing.assert_allclose(y, ys, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(x, xs, rtol=1e-10, atol=1e-12)


def assert_same_lsim(ours, theirs):
    """Same arity, order, shapes and values as control.matlab.lsim's (yout, T, xout)."""
    assert len(ours) == len(theirs) == 3
    for mine, peer, name in zip(ours, theirs, ("yout", "T", "xout")):
        assert np.shape(mine) == np.shape(peer), name
        np.testing.assert_allclose(mine, peer, rtol=1e-9, atol=1e-12, err_msg=name)


@pytest.mark.parametrize("m,p", [(1, 1), (2, 1), (1, 3), (2, 2)])
def test_lsim_is_python_controls_matlab_lsim_on_discrete_systems(m, p):
    from control.matlab import lsim as matlab_lsim
    rng = np.random.default_rng(10 * m + p)
    A, B, C = random_system(rng, 3, m, p)
    A *= 0.9 / max(abs(np.linalg.eigvals(A)))
    D = rng.standard_normal((p, m))
    T = np.arange(60) * 0.05
    U = rng.standard_normal((T.size, m)) if m > 1 else rng.standard_normal(T.size)
    X0 = rng.standard_normal(3)
    theirs = matlab_lsim(control.ss(A, B, C, D, 0.05), U, T, X0)
    assert_same_lsim(sl.lsim(control.ss(A, B, C, D, 0.05), U, T, X0), theirs)
    assert_same_lsim(sl.lsim(sl.ss(A, B, C, D, dt=0.05), U, T, X0), theirs)


def test_lsim_is_python_controls_matlab_lsim_on_held_inputs():
    # A constant input is the same whether held (ours) or interpolated (python-control).
    from control.matlab import lsim as matlab_lsim
    rng = np.random.default_rng(4)
    A, B, C = random_system(rng, 3, 1, 1)
    A -= 2 * np.eye(3)
    sys = control.ss(A, B, C, 0.5)
    T = np.linspace(0, 4, 81)
    assert_same_lsim(sl.lsim(sys, 0.7, T, [1.0, -1.0, 0.5]), matlab_lsim(sys, 0.7, T, [1.0, -1.0, 0.5]))
    y, _, _ = sl.lsim(sys, 0.7, T)
    assert y.ndim == 1  # SISO: 1-D, as python-control squeezes it


def test_step_info_closed_forms():
    wn, zeta = 2.0, 0.5
    sys = control.tf([wn ** 2], [1, 2 * zeta * wn, wn ** 2])
    info = sl.step_info(control.ss(sys))
    wd = wn * math.sqrt(1 - zeta ** 2)
    assert info["PeakTime"] == pytest.approx(math.pi / wd, abs=1e-9)
    assert info["Overshoot"] == pytest.approx(100 * math.exp(-math.pi * zeta / math.sqrt(1 - zeta ** 2)), abs=1e-9)
    first = sl.step_info(control.ss(control.tf([1], [1, 1])))
    assert first["RiseTime"] == pytest.approx(math.log(9), abs=1e-9)
    assert first["SettlingTime"] == pytest.approx(math.log(50), abs=1e-9)


@pytest.mark.parametrize("num,den", [([4], [1, 2, 4]), ([1, 3], [1, 4, 3, 2]), ([-1, 1], [1, 3, 2]),
                                     ([2, 0.5], [1, 1.2, 0.8, 0.1])])
def test_step_info_agrees_with_python_control_on_a_dense_grid(num, den):
    sys = control.ss(control.tf(num, den))
    ours = sl.step_info(sys)
    T = np.linspace(0, 200, 200001)
    theirs = control.step_info(sys, T=T)
    dt = T[1] - T[0]
    # python-control reads values off its grid: times are off by up to one step, and
    # SettlingMin/Max (taken from the first sample past 90 %) by up to one step of slope.
    _, y = control.step_response(sys, T=T)
    slack = float(2 * dt * np.abs(np.diff(np.asarray(y, dtype=float).ravel()) / dt).max())
    for key in ("RiseTime", "SettlingTime"):
        assert ours[key] == pytest.approx(theirs[key], abs=2 * dt), key
    for key in ("SettlingMin", "SettlingMax"):
        assert ours[key] == pytest.approx(theirs[key], abs=slack), key
    for key in ("Peak", "Overshoot", "Undershoot", "SteadyStateValue"):
        assert ours[key] == pytest.approx(theirs[key], rel=1e-6, abs=1e-6), key
    if ours["Overshoot"] > 0:
        assert ours["PeakTime"] == pytest.approx(theirs["PeakTime"], abs=2 * dt)


def measured_step(rng, T):
    """A noisy, lightly damped measured step response (not from any model we know the answer of)."""
    wn, zeta = 3.0, 0.3
    wd = wn * math.sqrt(1 - zeta ** 2)
    y = 1 - np.exp(-zeta * wn * T) * (np.cos(wd * T) + zeta * wn / wd * np.sin(wd * T))
    return 2.5 * y + rng.normal(0.0, 0.004, T.size)


def test_step_info_on_measured_data_equals_python_control():
    rng = np.random.default_rng(8)
    T = np.linspace(0, 8, 801)
    y = measured_step(rng, T)
    assert sl.step_info(y, T) == control.step_info(y, T=T)
    assert sl.step_info(y, T=T, SettlingTimeThreshold=0.05, RiseTimeLimits=(0.05, 0.95)) == \
        control.step_info(y, T=T, SettlingTimeThreshold=0.05, RiseTimeLimits=(0.05, 0.95))
    assert sl.step_info(y, T, yfinal=2.5) == control.step_info(y, T=T, yfinal=2.5)
    assert sl.step_info(-y, T) == control.step_info(-y, T=T)  # a negative final value
    ours = sl.step_info(y, T)
    assert ours["SteadyStateValue"] == y[-1] and 30 < ours["Overshoot"] < 40


def test_step_info_on_measured_mimo_data_equals_python_control():
    rng = np.random.default_rng(9)
    T = np.linspace(0, 8, 401)
    gains = ([1.0, -0.5], [2.0, 0.3])  # output i, input j
    Y = np.stack([np.stack([measured_step(rng, T) * g for g in row]) for row in gains])
    assert Y.shape == (2, 2, T.size)
    assert sl.step_info(Y, T) == control.step_info(Y, T=T)


def test_step_info_of_a_system_on_a_grid_equals_python_control():
    sys = control.ss(control.tf([4, 1], [1, 1.2, 4]))
    T = np.linspace(0, 20, 2001)
    ours, theirs = sl.step_info(sys, T), control.step_info(sys, T=T)
    assert ours.keys() == theirs.keys()
    for key in ours:
        assert ours[key] == pytest.approx(theirs[key], rel=1e-9, abs=1e-12), key


def test_step_info_data_errors():
    with pytest.raises(sl.ArgumentError, match="needs T"):
        sl.step_info(np.ones(5))
    with pytest.raises(sl.ArgumentError, match="needs T"):
        sl.step_info(np.ones(5), T=np.arange(4))
    with pytest.raises(TypeError, match="not both"):
        sl.step_info(np.ones(5), np.arange(5), T=np.arange(5))


def test_step_info_mimo_shape():
    sys = control.ss([[-1, 0], [0, -2]], np.eye(2), np.eye(2), np.zeros((2, 2)))
    info = sl.step_info(sys)
    assert len(info) == 2 and len(info[0]) == 2
    assert info[1][1]["SteadyStateValue"] == pytest.approx(0.5)
