#!/usr/bin/env python3
"""lqr, dlqr, place, c2d and a Kalman step: servoloop.lti (C++ through Python) vs python-control,
same problems, with the accuracy of each (Riccati residual, pole error, difference to SciPy).

    python tools/bench/bench_lti.py [--n 10] [--repeat 200]
"""
import argparse
import time

import control
import numpy as np
import scipy.signal

import servoloop.lti as sl


def best_of(fn, repeat):
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best * 1e6  # us


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=10)
    ap.add_argument("--m", type=int, default=2)
    ap.add_argument("--repeat", type=int, default=200)
    a = ap.parse_args()
    rng = np.random.default_rng(0)
    n, m = a.n, a.m
    A = rng.standard_normal((n, n))
    B = rng.standard_normal((n, m))
    Q, R = np.eye(n), np.eye(m)
    Ad = A / (0.6 * max(abs(np.linalg.eigvals(A))))
    poles = -np.linspace(1, 3, n)
    rows = []

    def row(name, ours, theirs, acc_ours, acc_theirs):
        rows.append((name, best_of(ours, a.repeat), best_of(theirs, a.repeat), acc_ours, acc_theirs))

    K, S, _ = sl.lqr(A, B, Q, R)
    Kc, Sc, _ = control.lqr(A, B, Q, R)
    row("lqr", lambda: sl.lqr(A, B, Q, R), lambda: control.lqr(A, B, Q, R),
        sl.care_residual(A, B, Q, R, S), sl.care_residual(A, B, Q, R, Sc))
    K, S, _ = sl.dlqr(Ad, B, Q, R)
    Kc, Sc, _ = control.dlqr(Ad, B, Q, R)
    row("dlqr", lambda: sl.dlqr(Ad, B, Q, R), lambda: control.dlqr(Ad, B, Q, R),
        sl.dare_residual(Ad, B, Q, R, S), sl.dare_residual(Ad, B, Q, R, Sc))
    pe = lambda K: np.abs(np.sort(np.linalg.eigvals(A - B @ K).real) - np.sort(poles)).max()
    row("place", lambda: sl.place(A, B, poles), lambda: control.place(A, B, poles),
        pe(sl.place(A, B, poles)), pe(control.place(A, B, poles)))
    sys = control.ss(A, B, np.eye(n), np.zeros((n, m)))
    ours_sys = sl.ss(sys)
    ref = scipy.signal.cont2discrete((A, B, np.eye(n), np.zeros((n, m))), 0.01)[0]
    row("c2d zoh", lambda: sl.c2d(ours_sys, 0.01), lambda: control.c2d(sys, 0.01),
        np.abs(sl.c2d(ours_sys, 0.01).A - ref).max(), np.abs(control.c2d(sys, 0.01).A - ref).max())
    C = np.eye(1, n)
    kf = sl.KalmanFilter(Ad, B, C, 1e-3 * np.eye(n), np.eye(1), np.zeros(n), np.eye(n))
    y, u = np.zeros(1), np.zeros(m)
    P = np.eye(n)
    x = np.zeros(n)

    def numpy_kf_step():  # the reference a python-control user writes by hand
        nonlocal P, x
        S = C @ P @ C.T + 1.0
        Kk = P @ C.T / S
        x = x + (Kk @ (y - C @ x))
        IKC = np.eye(n) - Kk @ C
        P = IKC @ P @ IKC.T + Kk @ Kk.T
        x = Ad @ x + B @ u
        P = Ad @ P @ Ad.T + 1e-3 * np.eye(n)

    row("kalman step", lambda: (kf.update(y), kf.predict(u)), numpy_kf_step, float("nan"), float("nan"))
    print(f"n={n} m={m}, best of {a.repeat} [us]; accuracy: Riccati residual / max pole error / "
          "max |A_d - SciPy|")
    print(f"{'':12} {'servoloop':>10} {'python-control':>15} {'acc ours':>10} {'acc p-c':>10}")
    for name, t_ours, t_pc, e_ours, e_pc in rows:
        print(f"{name:12} {t_ours:10.1f} {t_pc:15.1f} {e_ours:10.2e} {e_pc:10.2e}")


if __name__ == "__main__":
    main()
