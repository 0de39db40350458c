#!/usr/bin/env python3
"""lqr, dlqr, place, c2d (zoh) and a Kalman step: servoloop in C++, servoloop through Python
(servoloop._core.lti and servoloop.lti) and python-control (and SciPy, to which python-control
delegates without slycot) in one run, on the same matrices, with the accuracy of each.

    python tools/bench/bench_lti.py --cpp build/<dir>/tools/bench/bench_lti [--sizes 2 6 12 24] [--json]

Times are MEDIANS over repeated timed batches (each batch repeats a call until it has lasted
about --batch-ms; the median of the per-call times over up to --batches batches, at least
--min-batches, each case stopping after --budget-s). By default (--clock cpu) a batch is timed
with the calling thread's CPU time, so that on a shared machine the time spent descheduled is not
counted; BLAS is limited to one thread (like Eigen in the C++ code) so that no work hides in
other threads. --clock wall uses the monotonic clock instead.

The C++ figures come from the bench_lti executable (tools/bench/bench_lti.cpp), which reads the
problem this script writes and returns its results, so every accuracy below is computed here
with the same formulas:

- lqr / dlqr: Frobenius norm of the CARE / DARE left-hand side at the returned S, evaluated in
  long double (so the check's own rounding does not hide the solver's).
- place: max |eig(A - B K) - p| over the requested poles p (eigenvalues matched one to one).
- c2d: max |[Ad Bd] - reference|, the reference being the Taylor series of
  expm([[A, B], [0, 0]] dt) summed in long double.
- Kalman: max relative error of x and P after the measurement sequence (update then predict,
  Joseph form) against the same recursion run in long double. python-control has no filter
  step, so its column is the NumPy code a python-control user writes (Joseph form).

Problems (seeded, --seed): A, B standard normal (n x n, n x m with m = min(2, n - 1)),
Q = I, R = diag(1..m); dlqr and the Kalman filter use Ad = A / (0.6 max|eig A|) (unstable,
spectral radius 1/0.6); place asks for poles -linspace(1, 3, n); c2d uses dt = 0.01 s; the
Kalman filter measures the first m states, W = 0.01 I, V = 0.1 I, P0 = I, 200 samples.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
import warnings

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")  # before numpy loads BLAS: single-threaded, as Eigen here

import control
import numpy as np
import scipy
import scipy.linalg
import scipy.optimize
import scipy.signal

import servoloop.lti as sl
from servoloop._core import lti as core

CASES = ("lqr", "dlqr", "place", "c2d", "kalman")
IMPLS = ("C++", "_core.lti", "servoloop.lti", "python-control", "SciPy")
LD = np.longdouble
# The speed goals (python-control's time over the C++ time, at least): the Riccati designs at
# every size (issue 18); the other cases have none beyond staying ahead.
GOALS = {"lqr": ">= 10x", "dlqr": ">= 10x"}
DT = 0.01
STEPS = 200


# ---------------------------------------------------------------------------- problems

def make_problem(n: int, seed: int) -> dict:
    rng = np.random.default_rng(seed + n)
    m = min(2, n - 1)
    A = rng.standard_normal((n, n))
    B = rng.standard_normal((n, m))
    return {
        "A": A, "B": B, "Q": np.eye(n), "R": np.diag(np.arange(1.0, m + 1)),
        "Ad": A / (0.6 * np.abs(np.linalg.eigvals(A)).max()),
        "poles": -np.linspace(1.0, 3.0, n)[None, :], "dt": np.array([[DT]]),
        "C": np.eye(m, n), "W": 0.01 * np.eye(n), "V": 0.1 * np.eye(m),
        "x0": np.zeros((1, n)), "P0": np.eye(n),
        "U": rng.standard_normal((STEPS, m)), "Y": rng.standard_normal((STEPS, m)),
    }


def write_problem(path: str, prob: dict) -> None:
    with open(path, "w") as f:
        for name, M in prob.items():
            M = np.atleast_2d(M)
            f.write(f"{name} {M.shape[0]} {M.shape[1]} " + " ".join(repr(float(v)) for v in M.ravel()) + "\n")


# ---------------------------------------------------------------------------- timing

def time_batches(fn, a) -> dict:
    """Median (and quartiles) of the per-call time over timed batches [us], like bench_lti.cpp."""
    clock = time.thread_time if a.clock == "cpu" else time.perf_counter
    fn()
    t0 = clock()
    fn()
    once_us = max((clock() - t0) * 1e6, 1e-3)
    calls = max(1, int(np.ceil(a.batch_ms * 1e3 / once_us)))
    per_call = []
    start = time.perf_counter()
    while len(per_call) < a.batches:
        t0 = clock()
        for _ in range(calls):
            fn()
        per_call.append((clock() - t0) * 1e6 / calls)
        if len(per_call) >= a.min_batches and time.perf_counter() - start > a.budget_s:
            break
    q1, med, q3 = np.percentile(per_call, [25, 50, 75])
    return {"median_us": med, "q1_us": q1, "q3_us": q3, "batches": len(per_call), "calls_per_batch": calls}


def run_cpp(exe: str, prob: dict, a) -> tuple[dict, dict]:
    with tempfile.NamedTemporaryFile("w", suffix=".txt", delete=False) as f:
        path = f.name
    try:
        write_problem(path, prob)
        out = subprocess.run([exe, path, "--clock", a.clock, "--batches", str(a.batches),
                              "--min-batches", str(a.min_batches), "--batch-us", str(a.batch_ms * 1e3),
                              "--budget-s", str(a.budget_s)],
                             check=True, capture_output=True, text=True).stdout
    finally:
        os.unlink(path)
    rec = json.loads(out)
    r = {k: np.array(v) for k, v in rec["results"].items()}
    results = {"lqr": r["lqr_S"], "dlqr": r["dlqr_S"], "place": r["place_K"],
               "c2d": (r["c2d_A"], r["c2d_B"]), "kalman": (r["kf_x"].ravel(), r["kf_P"])}
    return rec["timings"], results


# ---------------------------------------------------------------------------- accuracy

def ld_solve(M: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """M^-1 rhs in long double (Gaussian elimination, partial pivoting; numpy.linalg has no LD)."""
    M, X = M.astype(LD).copy(), rhs.astype(LD).copy()
    k = M.shape[0]
    for c in range(k):
        piv = c + int(np.argmax(np.abs(M[c:, c])))
        M[[c, piv]], X[[c, piv]] = M[[piv, c]], X[[piv, c]]
        for r in range(c + 1, k):
            f = M[r, c] / M[c, c]
            M[r] -= f * M[c]
            X[r] -= f * X[c]
    for c in reversed(range(k)):
        X[c] = (X[c] - M[c, c + 1:] @ X[c + 1:]) / M[c, c]
    return X


def care_residual(p: dict, S: np.ndarray) -> float:
    A, B, Q, R = (p[k].astype(LD) for k in ("A", "B", "Q", "R"))
    X = S.astype(LD)
    res = A.T @ X + X @ A - X @ B @ ld_solve(R, B.T @ X) + Q
    return float(np.sqrt((res ** 2).sum()))


def dare_residual(p: dict, S: np.ndarray) -> float:
    A, B, Q, R = (p[k].astype(LD) for k in ("Ad", "B", "Q", "R"))
    X = S.astype(LD)
    res = A.T @ X @ A - X - A.T @ X @ B @ ld_solve(B.T @ X @ B + R, B.T @ X @ A) + Q
    return float(np.sqrt((res ** 2).sum()))


def pole_error(p: dict, K: np.ndarray) -> float:
    got = np.linalg.eigvals(p["A"] - p["B"] @ K)
    want = p["poles"].ravel()
    dist = np.abs(got[:, None] - want[None, :])
    rows, cols = scipy.optimize.linear_sum_assignment(dist)
    return float(dist[rows, cols].max())


def zoh_reference(p: dict) -> np.ndarray:
    n, m = p["B"].shape
    M = np.zeros((n + m, n + m), dtype=LD)
    M[:n, :n], M[:n, n:] = p["A"].astype(LD), p["B"].astype(LD)
    M *= LD(DT)
    term, total = np.eye(n + m, dtype=LD), np.eye(n + m, dtype=LD)
    for k in range(1, 40):  # ||M|| ~ 0.05: the terms fall below 1e-60 long before k = 40
        term = term @ M / LD(k)
        total = total + term
    return total[:n, :]


def c2d_error(p: dict, AdBd) -> float:
    return float(np.abs(np.hstack(AdBd).astype(LD) - zoh_reference(p)).max())


def kalman_run(p: dict, dtype) -> tuple[np.ndarray, np.ndarray]:
    """The Joseph-form recursion a python-control user writes, in the given precision."""
    A, B, C, W, V = (p[k].astype(dtype) for k in ("Ad", "B", "C", "W", "V"))
    solve = ld_solve if dtype is LD else np.linalg.solve
    x, P, eye = p["x0"].ravel().astype(dtype), p["P0"].astype(dtype), np.eye(len(A), dtype=dtype)
    for y, u in zip(p["Y"].astype(dtype), p["U"].astype(dtype)):
        x, P = numpy_kalman_step(A, B, C, W, V, x, P, y, u, solve, eye)
    return x, P


def numpy_kalman_step(A, B, C, W, V, x, P, y, u, solve, eye):
    K = solve(C @ P @ C.T + V, C @ P).T
    x = x + K @ (y - C @ x)
    IKC = eye - K @ C
    P = IKC @ P @ IKC.T + K @ V @ K.T
    return A @ x + B @ u, A @ P @ A.T + W


def kalman_error(p: dict, xP, ref) -> float:
    return float(max(np.abs(v.astype(LD) - r).max() / np.abs(r).max() for v, r in zip(xP, ref)))


def accuracy(case: str, p: dict, result, kalman_ref) -> float:
    if result is None:
        return float("nan")
    return {"lqr": lambda: care_residual(p, result), "dlqr": lambda: dare_residual(p, result),
            "place": lambda: pole_error(p, result), "c2d": lambda: c2d_error(p, result),
            "kalman": lambda: kalman_error(p, result, kalman_ref)}[case]()


# ---------------------------------------------------------------------------- Python cases

def kalman_stepper(kf, p: dict):
    """update(y_k) then predict(u_k) through the sequence, cycling; kf has update/predict."""
    k = [0]

    def step():
        i = k[0]
        kf.update(p["Y"][i])
        kf.predict(p["U"][i])
        k[0] = (i + 1) % STEPS
    return step


class NumpyKalman:
    """The python-control user's filter: NumPy, Joseph form (python-control has no filter step)."""

    def __init__(self, p: dict):
        self.m = [p[k] for k in ("Ad", "B", "C", "W", "V")]
        self.x, self.P, self.eye = p["x0"].ravel().copy(), p["P0"].copy(), np.eye(len(p["A"]))
        self.y = None

    def update(self, y):
        self.y = y

    def predict(self, u):
        self.x, self.P = numpy_kalman_step(*self.m, self.x, self.P, self.y, u, np.linalg.solve, self.eye)


def python_impls(p: dict) -> dict:
    """{impl: {case: (call, result_of)}}; result_of() gives what accuracy() judges."""
    A, B, Q, R, Ad = (p[k] for k in ("A", "B", "Q", "R", "Ad"))
    poles = p["poles"].ravel()
    C, D = np.eye(len(A)), np.zeros(B.shape)
    sys_pc, sys_core = control.ss(A, B, C, D), core.StateSpace(A, B)
    kf_args = (Ad, B, p["C"], p["W"], p["V"], p["x0"].ravel(), p["P0"])

    def kalman(make):
        def result():
            kf = make()
            run = kalman_stepper(kf, p)
            for _ in range(STEPS):
                run()
            return (np.asarray(kf.x).ravel(), np.asarray(kf.P))
        return kalman_stepper(make(), p), result

    def scipy_lqr():
        S = scipy.linalg.solve_continuous_are(A, B, Q, R)
        return np.linalg.solve(R, B.T @ S), S

    def scipy_dlqr():
        S = scipy.linalg.solve_discrete_are(Ad, B, Q, R)
        return np.linalg.solve(B.T @ S @ B + R, B.T @ S @ Ad), S

    def scipy_c2d():
        d = scipy.signal.cont2discrete((A, B, C, D), DT, method="zoh")
        return d[0], d[1]

    def pc_c2d():
        d = control.c2d(sys_pc, DT)
        return d.A, d.B

    def core_c2d():
        d = core.c2d(sys_core, DT, "zoh", None)
        return d.A, d.B

    def sl_c2d():
        d = sl.c2d(sys_core, DT)
        return d.A, d.B

    def same(call, pick):
        return call, lambda: pick(call())

    cplx = poles.astype(complex)
    return {
        "_core.lti": {
            "lqr": same(lambda: core.lqr(A, B, Q, R, None), lambda r: r[1]),
            "dlqr": same(lambda: core.dlqr(Ad, B, Q, R, None), lambda r: r[1]),
            "place": same(lambda: core.place(A, B, cplx), lambda r: r),
            "c2d": same(core_c2d, lambda r: r),
            "kalman": kalman(lambda: core.KalmanFilter(*kf_args)),
        },
        "servoloop.lti": {
            "lqr": same(lambda: sl.lqr(A, B, Q, R), lambda r: r[1]),
            "dlqr": same(lambda: sl.dlqr(Ad, B, Q, R), lambda r: r[1]),
            "place": same(lambda: sl.place(A, B, poles), lambda r: r),
            "c2d": same(sl_c2d, lambda r: r),
            "kalman": kalman(lambda: sl.KalmanFilter(*kf_args)),
        },
        "python-control": {
            "lqr": same(lambda: control.lqr(A, B, Q, R), lambda r: r[1]),
            "dlqr": same(lambda: control.dlqr(Ad, B, Q, R), lambda r: r[1]),
            "place": same(lambda: control.place(A, B, poles), lambda r: r),
            "c2d": same(pc_c2d, lambda r: r),
            "kalman": kalman(lambda: NumpyKalman(p)),
        },
        "SciPy": {
            "lqr": same(scipy_lqr, lambda r: r[1]),
            "dlqr": same(scipy_dlqr, lambda r: r[1]),
            "place": same(lambda: scipy.signal.place_poles(A, B, poles, method="YT").gain_matrix, lambda r: r),
            "c2d": same(scipy_c2d, lambda r: r),
        },
    }


# ---------------------------------------------------------------------------- report

def bench_size(n: int, a) -> list[dict]:
    p = make_problem(n, a.seed)
    kalman_ref = kalman_run(p, LD)
    rows = {case: {"n": n, "m": p["B"].shape[1], "case": case, "time_us": {}, "spread": {}, "error": {},
                   "warning": {}} for case in CASES}

    def record(impl, case, timing, result, warning=None):
        row = rows[case]
        row["time_us"][impl] = timing["median_us"]
        row["spread"][impl] = (timing["q3_us"] - timing["q1_us"]) / timing["median_us"]
        row["error"][impl] = accuracy(case, p, result, kalman_ref)
        if warning:
            row["warning"][impl] = warning

    if a.cpp:
        timings, results = run_cpp(a.cpp, p, a)
        for case in CASES:
            record("C++", case, timings[case], results[case])
    for impl, cases in python_impls(p).items():
        for case, (call, result_of) in cases.items():
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                result = result_of()  # the call whose result is judged: its warnings are noted
            timing = time_batches(call, a)
            record(impl, case, timing, result, str(caught[0].message).splitlines()[0] if caught else None)
    return list(rows.values())


def fmt_us(t) -> str:
    if t is None:
        return ""
    return f"{t:.0f}" if t >= 100 else f"{t:.1f}" if t >= 10 else f"{t:.2f}"


def fmt_err(e) -> str:
    return "" if e is None or np.isnan(e) else "0" if e == 0 else f"{e:.1e}"


def markdown(rows: list[dict]) -> str:
    label = {"lqr": "lqr", "dlqr": "dlqr", "place": "place", "c2d": "c2d zoh", "kalman": "Kalman update+predict"}
    notes = {}  # warning text -> footnote number

    def cell(r, impl):
        text = fmt_us(r["time_us"].get(impl))
        w = r["warning"].get(impl)
        return text if not w else f"{text} [{notes.setdefault(w, len(notes) + 1)}]"

    out = ["| n (m) | case | " + " | ".join(f"{i} [us]" for i in IMPLS) +
           " | p-c / C++ | goal | p-c / servoloop.lti | error C++ | error servoloop.lti | error p-c | error SciPy |",
           "|---|---|" + "---:|" * (len(IMPLS) + 7)]
    for r in rows:
        t, e = r["time_us"], r["error"]
        pc = t.get("python-control")
        ratio = lambda impl: f"{pc / t[impl]:.1f}x" if pc and impl in t else ""
        out.append(f"| {r['n']} ({r['m']}) | {label[r['case']]} | " + " | ".join(cell(r, i) for i in IMPLS) +
                   f" | {ratio('C++')} | {GOALS.get(r['case'], '')} | {ratio('servoloop.lti')} | " +
                   " | ".join(fmt_err(e.get(i)) for i in ("C++", "servoloop.lti", "python-control", "SciPy")) + " |")
    spread = max(s for r in rows for s in r["spread"].values())
    out.append(f"\nLargest interquartile range of a case: {100 * spread:.0f}% of its median.")
    out += [f"[{k}] warned: {w}" for w, k in notes.items()]
    return "\n".join(out)


def cpu_model() -> str:
    try:
        with open("/proc/cpuinfo") as f:
            return next(line.split(":", 1)[1].strip() for line in f if line.startswith("model name"))
    except (OSError, StopIteration):
        return platform.machine()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cpp", help="path of the bench_lti executable (C++ figures; left out without it)")
    ap.add_argument("--sizes", type=int, nargs="+", default=[2, 6, 12, 24], help="state dimensions n")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--clock", choices=("cpu", "wall"), default="cpu",
                    help="time batches with the thread's CPU time (default) or the wall clock")
    ap.add_argument("--batches", type=int, default=21, help="most timed batches per case (median)")
    ap.add_argument("--min-batches", type=int, default=5, help="fewest timed batches per case")
    ap.add_argument("--batch-ms", type=float, default=5.0, help="length of a batch [ms]")
    ap.add_argument("--budget-s", type=float, default=3.0, help="a case stops after this [s] (min-batches done)")
    ap.add_argument("--json", action="store_true", help="one JSON object per row instead of the table")
    a = ap.parse_args(argv)
    if not a.cpp:
        print("no --cpp: the C++ figures are left out", file=sys.stderr)
    load = os.getloadavg()[0]
    rows = [row for n in a.sizes for row in bench_size(n, a)]
    if a.json:
        for r in rows:
            print(json.dumps(r))
        return 0
    print(f"servoloop.lti benchmark, medians of timed batches [us of {a.clock} time per call]; {cpu_model()}, "
          f"{os.cpu_count()} CPUs (load average {load:.1f} at the start), Python {platform.python_version()}, "
          f"numpy {np.__version__}, SciPy {scipy.__version__}, python-control {control.__version__}, "
          f"{time.strftime('%Y-%m-%d')}\n")
    print(markdown(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
