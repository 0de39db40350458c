"""servoloop's filters against scipy.signal: the same designs (butter, iirnotch, the ZOH
first-order section) and lfilter on the same input, to 1e-12."""

from __future__ import annotations

import math
from decimal import Decimal, getcontext

import numpy as np
import pytest
from scipy import signal

from servoloop import ConfigError
from servoloop.trajectory import Biquad, FirstOrderLowPass, MovingAverage

TOL = 1e-12
CASES = [(1.0, 1e-3), (10.0, 1e-3), (100.0, 1e-3), (400.0, 1e-3), (3.0, 1e-2), (2000.0, 1e-4)]


def by_imag(z: np.ndarray) -> np.ndarray:
    """Conjugate pairs in a fixed order (sorting by real part trips over 1-ulp differences)."""
    z = np.asarray(z)
    return z[np.argsort(z.imag)]


def noise(n: int = 50_000, seed: int = 1) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.cumsum(rng.normal(size=n)) * 0.01 + rng.normal(size=n)


@pytest.mark.parametrize("fc,dt", CASES)
def test_first_order_tustin_is_scipy_butter_1(fc: float, dt: float) -> None:
    f = FirstOrderLowPass.from_cutoff(fc, dt)
    b, a = signal.butter(1, fc, fs=1.0 / dt)
    k = math.tan(math.pi * fc * dt)
    # b0 = (1 + a1)/2 for unit DC gain: a1's rounding moves it by ~eps/K (docs/filters.md).
    np.testing.assert_allclose(f.coefficients[0], b, rtol=1e-13 + 1e-16 / k, atol=1e-16)
    np.testing.assert_allclose(f.coefficients[1], a, rtol=1e-13, atol=1e-16)
    x = noise()
    np.testing.assert_allclose(f.update(x), signal.lfilter(b, a, x), rtol=0, atol=TOL)
    # -3 dB exactly at the cutoff, pole where the design says.
    _, h = signal.freqz(b, a, worN=[fc], fs=1.0 / dt)
    assert abs(abs(h[0]) - math.sqrt(0.5)) < 1e-12
    assert f.pole == pytest.approx(signal.tf2zpk(b, a)[1][0], abs=1e-14)


@pytest.mark.parametrize("fc,dt", CASES)
def test_first_order_exponential_is_the_zoh_section_one_sample_ahead(fc: float, dt: float) -> None:
    tau = 1.0 / (2 * math.pi * fc)
    f = FirstOrderLowPass.from_time_constant(tau, dt, discretization="exponential")
    assert f.discretization == "exponential"
    # scipy's exact ZOH discretization of 1/(tau s + 1) delays by one sample: y_zoh[k+1] = y[k].
    num, den, _ = signal.cont2discrete(([1.0], [tau, 1.0]), dt, method="zoh")
    x = noise()
    y_zoh = signal.lfilter(np.ravel(num), np.ravel(den), np.append(x, 0.0))
    np.testing.assert_allclose(f.update(x), y_zoh[1:], rtol=0, atol=TOL)
    assert f.pole == pytest.approx(-den[1], rel=1e-13)  # scipy takes expm of the state matrix


@pytest.mark.parametrize("discretization", ["tustin", "exponential"])
def test_first_order_reset_is_lfilter_zi(discretization: str) -> None:
    f = FirstOrderLowPass.from_cutoff(25.0, 1e-3, discretization=discretization)
    b, a = f.coefficients
    f.reset(2.5)
    x = noise(5000, seed=3) + 2.5
    y_ref, _ = signal.lfilter(b, a, x, zi=signal.lfilter_zi(b, a) * 2.5)
    np.testing.assert_allclose(f.update(x), y_ref, rtol=0, atol=TOL)


@pytest.mark.parametrize("window", [1, 3, 16, 1000])
def test_moving_average_is_lfilter_fir(window: int) -> None:
    f = MovingAverage(window)
    x = noise(200_000, seed=window) + 100.0  # an offset: the case where running sums drift
    y_ref = signal.lfilter(np.ones(window) / window, [1.0], x)
    np.testing.assert_allclose(f.update(x), y_ref, rtol=0, atol=TOL * 100)
    g = MovingAverage(window)
    g.reset(4.0)
    assert g.update(4.0) == pytest.approx(4.0, abs=1e-15)


def exact_butterworth_output(fc: float, dt: float, x: np.ndarray) -> np.ndarray:
    """The design's coefficients to 50 digits, filtered in 64-bit-mantissa long double."""
    getcontext().prec = 50
    k = Decimal(math.tan(math.pi * fc * dt))
    r2k = Decimal(2).sqrt() * k
    n = 1 + r2k + k * k
    b = np.array([k * k / n, 2 * k * k / n, k * k / n], dtype=object)
    a = np.array([Decimal(1), 2 * (k * k - 1) / n, (1 - r2k + k * k) / n], dtype=object)
    to_ld = np.vectorize(lambda d: np.longdouble(str(d)), otypes=[np.longdouble])
    return signal.lfilter(to_ld(b), to_ld(a), x.astype(np.longdouble))


@pytest.mark.parametrize("fc,dt", CASES)
def test_butterworth_is_scipy_butter_2(fc: float, dt: float) -> None:
    f = Biquad.butterworth_low_pass(fc, dt)
    b, a = signal.butter(2, fc, fs=1.0 / dt)
    k = math.tan(math.pi * fc * dt)
    # b0 = (1 + a1 + a2)/4 for unit DC gain: the rounding of a1, a2 moves it by ~eps/K^2.
    np.testing.assert_allclose(f.coefficients[0], b, rtol=1e-13 + 1e-16 / k**2, atol=1e-17)
    np.testing.assert_allclose(f.coefficients[1], a, rtol=1e-13, atol=1e-15)
    x = noise()
    ours, theirs = f.update(x), signal.lfilter(b, a, x)
    if k * k > 1e-4:
        np.testing.assert_allclose(ours, theirs, rtol=0, atol=TOL)
    else:
        # 1 + a1 + a2 = 4K^2/n: one ulp in a1 or a2 moves the DC gain by ~eps/K^2 (3e-12 at
        # fc/fs = 1e-3) in scipy's coefficients; ours keep it at 1. So both against the exact
        # design: ours is to be no further from it than scipy is.
        truth = exact_butterworth_output(fc, dt, x)
        err_ours = float(np.max(np.abs(ours - truth)))
        err_scipy = float(np.max(np.abs(theirs - truth)))
        assert err_ours <= max(TOL, 2.0 * err_scipy), (err_ours, err_scipy)
    _, h = signal.freqz(b, a, worN=[fc], fs=1.0 / dt)
    assert abs(abs(h[0]) - math.sqrt(0.5)) < 1e-12
    _, poles, _ = signal.tf2zpk(b, a)
    np.testing.assert_allclose(by_imag(f.poles), by_imag(poles), atol=1e-12)
    np.testing.assert_allclose(f.magnitude(np.array([0.0, fc]), dt), [1.0, math.sqrt(0.5)],
                               atol=1e-11)


NOTCHES = [(50.0, 30.0, 1e-3), (50.0, 2.0, 1e-3), (120.0, 0.8, 1e-3), (7.0, 10.0, 1e-2),
           (1000.0, 5.0, 1e-4)]


@pytest.mark.parametrize("f0,q,dt", NOTCHES)
def test_notch_is_scipy_iirnotch(f0: float, q: float, dt: float) -> None:
    f = Biquad.notch(f0, q, dt)
    b, a = signal.iirnotch(f0, q, fs=1.0 / dt)
    np.testing.assert_allclose(f.coefficients[0], b, rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(f.coefficients[1], a, rtol=1e-13, atol=1e-15)
    x = noise()
    np.testing.assert_allclose(f.update(x), signal.lfilter(b, a, x), rtol=0, atol=TOL)
    # Zero gain at f0, and the -3 dB points f0/Q apart.
    fs = 1.0 / dt
    w, h = signal.freqz(b, a, worN=200_001, fs=fs)
    assert abs(signal.freqz(b, a, worN=[f0], fs=fs)[1][0]) < 1e-12
    below = w[np.abs(h) < math.sqrt(0.5)]
    assert below.max() - below.min() == pytest.approx(f0 / q, abs=2 * fs / 2 / 200_000)
    _, poles, _ = signal.tf2zpk(b, a)
    np.testing.assert_allclose(by_imag(f.poles), by_imag(poles), atol=1e-12)
    np.testing.assert_allclose(np.abs(f.zeros), 1.0, atol=1e-13)


def test_biquad_from_scipy_coefficients_and_reset() -> None:
    b, a = signal.butter(2, 0.1)  # normalised: any scipy section runs through Biquad
    f = Biquad(b * 3.0, a * 3.0)  # a[0] != 1 is normalised away
    f.reset(-1.0)
    x = noise(3000, seed=9) - 1.0
    y_ref, _ = signal.lfilter(b, a, x, zi=signal.lfilter_zi(b, a) * -1.0)
    np.testing.assert_allclose(f.update(x), y_ref, rtol=0, atol=TOL)


def test_non_finite_samples_are_counted_and_ignored() -> None:
    for f in (FirstOrderLowPass.from_cutoff(10.0, 1e-3), MovingAverage(4),
              Biquad.butterworth_low_pass(10.0, 1e-3), Biquad.notch(50.0, 5.0, 1e-3)):
        y = f.update(np.ones(10))
        out = f.update(np.array([np.nan, np.inf, -np.inf]))
        assert np.all(out == y[-1]) and f.rejected_count == 3


def test_bad_parameters_raise_config_error() -> None:
    with pytest.raises(ConfigError, match="Nyquist"):
        FirstOrderLowPass.from_cutoff(600.0, 1e-3)
    with pytest.raises(ConfigError, match="discretization"):
        FirstOrderLowPass.from_cutoff(10.0, 1e-3, discretization="euler")
    with pytest.raises(ConfigError, match="window"):
        MovingAverage(0)
    with pytest.raises(ConfigError, match="q"):
        Biquad.notch(50.0, -1.0, 1e-3)
    with pytest.raises(ConfigError, match="unit circle"):
        Biquad([1.0, 0.0, 0.0], [1.0, 0.0, 1.5])
