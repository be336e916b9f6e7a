"""The tooth-timing sensor model against analytic cases (docs/model.md, "Speed sensors")."""

from __future__ import annotations

import numpy as np
import pytest

from powertrain_sim.sensors import ToothSensor, deconvolve, measure, tooth_speeds

TWO_PI = 2.0 * np.pi


def _fine(duration: float, rate: float = 200_000.0) -> np.ndarray:
    return np.arange(round(duration * rate) + 1) / rate


def test_constant_speed_is_exact_without_quantisation() -> None:
    t = _fine(0.5)
    w0 = 157.0
    out = np.arange(50, 450) * 1_000_000  # 1 kHz, 0.05-0.45 s
    w = measure(ToothSensor(60), t, w0 * t, out)
    np.testing.assert_allclose(w, w0, rtol=1e-9)


@pytest.mark.parametrize("res", [1e-6, 1e-5])
def test_constant_speed_within_quantisation(res: float) -> None:
    t = _fine(0.5)
    w0, teeth = 157.0, 60
    period = TWO_PI / teeth / w0  # 0.667 ms
    _, w, _ = tooth_speeds(ToothSensor(teeth, timer_resolution_s=res), t, w0 * t + 0.01)
    # a period measured in whole ticks is off by less than one tick
    bound = w0 * res / (period - res)
    assert np.max(np.abs(w - w0)) <= bound * (1 + 1e-9)
    assert np.max(np.abs(w - w0)) > 0.2 * bound  # and quantisation does show
    assert abs(np.mean(w) - w0) < 0.1 * bound  # unbiased over many periods


def _fit(stamps: np.ndarray, w: np.ndarray, f: float) -> tuple[float, float, float]:
    """Least-squares mean, amplitude and phase of w = m + A sin(2 pi f t + phi)."""
    a = np.column_stack([np.ones_like(stamps), np.sin(TWO_PI * f * stamps),
                         np.cos(TWO_PI * f * stamps)])
    (m, s, c), *_ = np.linalg.lstsq(a, w, rcond=None)
    return float(m), float(np.hypot(s, c)), float(np.arctan2(c, s))


@pytest.mark.parametrize(("teeth", "f"), [(4, 20.0), (8, 30.0), (60, 100.0)])
@pytest.mark.parametrize("stamp", ["middle", "end"])
def test_sinusoid_through_teeth_is_the_sinc_of_one_tooth_period(teeth: int, f: float,
                                                                 stamp: str) -> None:
    """omega = wbar + a sin(2 pi f t): the per-tooth speed has amplitude a sinc(f T) and,
    stamped at the period's end, a phase lag of pi f T (none at the middle)."""
    wbar, a = 100.0, 0.5
    t = _fine(2.0, 400_000.0)
    theta = wbar * t - a / (TWO_PI * f) * np.cos(TWO_PI * f * t)
    stamps, w, _ = tooth_speeds(ToothSensor(teeth, stamp=stamp), t, theta)
    m, amp, phase = _fit(stamps, w, f)
    period = TWO_PI / teeth / wbar
    assert m == pytest.approx(wbar, rel=1e-5)
    assert amp == pytest.approx(a * np.sinc(f * period), rel=2e-3)
    lag = np.pi * f * period if stamp == "end" else 0.0
    assert -phase == pytest.approx(lag, abs=2e-3)
    assert np.sinc(f * period) < 0.999  # the case does attenuate (fT not negligible)


def test_jitter_noise_level() -> None:
    t = _fine(2.0)
    w0, teeth, jit = 157.0, 60, 2e-6
    _, w, _ = tooth_speeds(ToothSensor(teeth, jitter_s=jit, seed=1), t, w0 * t + 0.01)
    period = TWO_PI / teeth / w0
    # two independent edges per period: std of the period sqrt(2) jitter
    assert np.std(w) == pytest.approx(w0 * np.sqrt(2) * jit / period, rel=0.1)
    again = tooth_speeds(ToothSensor(teeth, jitter_s=jit, seed=1), t, w0 * t + 0.01)[1]
    np.testing.assert_array_equal(w, again)  # a seed reproduces


def test_rest_and_standstill() -> None:
    t = _fine(1.0)
    theta = np.where(t < 0.5, 100.0 * t, 50.0)  # turns, then stops dead at 0.5 s
    out = np.arange(0, 1000) * 1_000_000
    w = measure(ToothSensor(60), t, theta + 1e-3, out)
    assert w[0] == 0.0  # no two edges yet
    np.testing.assert_allclose(w[10:490], 100.0, rtol=1e-6)
    assert w[-1] < 0.3  # long after the last edge: at most one tooth in 0.5 s
    assert np.all(np.diff(w[520:]) <= 0)


@pytest.mark.parametrize("bad", [dict(teeth=0), dict(teeth=1.5), dict(teeth=10, jitter_s=-1.0),
                                 dict(teeth=10, timer_resolution_s=float("nan")),
                                 dict(teeth=10, stamp="start")])
def test_bad_sensor(bad: dict) -> None:
    with pytest.raises(ValueError):
        ToothSensor(**bad)


def test_bad_history() -> None:
    s = ToothSensor(10)
    with pytest.raises(ValueError, match="not decrease"):
        measure(s, np.array([0.0, 1.0, 2.0]), np.array([0.0, 2.0, 1.0]), np.array([0]))
    with pytest.raises(ValueError, match="integer"):
        measure(s, np.array([0.0, 1.0]), np.array([0.0, 2.0]), np.array([0.5]))


# --- the sensor model inverted (sensors/invert.py) ---------------------------------------

def _grid(duration: float, rate: float = 1000.0) -> np.ndarray:
    return np.rint(np.arange(round(duration * rate) + 1) / rate * 1e9).astype(np.int64)


def test_deconvolve_leaves_a_constant_speed() -> None:
    """Constant from t = 0: exact once the start's step (read as a ramp from rest) has
    passed the low pass."""
    t = _fine(1.0)
    ns = _grid(1.0)
    m = measure(ToothSensor(60), t, 80.0 * t, ns)
    u = deconvolve(ToothSensor(60), ns, m)
    np.testing.assert_allclose(u[100:], m[100:], rtol=1e-9)
    assert u[0] == m[0] == 0.0


@pytest.mark.parametrize(("stamp", "amp_tol", "phase_tol"), [("middle", 0.01, 0.01), ("end", 0.03, 0.06)])
def test_deconvolve_undoes_the_tooth_average_of_a_sinusoid(stamp: str, amp_tol: float,
                                                           phase_tol: float) -> None:
    """omega = wbar + a sin(2 pi f t) through 12 teeth at 1 kHz: measured 0.88 a (the
    period's average and the linear resampling) and, stamped at the period's end, a lag of
    about 2 pi f T / 2 (0.49 rad); inverted, the truth's amplitude and phase. The end stamp's
    lag slows the fixed-point iteration (|1 - G| = 0.47 against 0.12), hence its wider bounds."""
    wbar, a, f, teeth = 100.0, 5.0, 30.0, 12
    t = _fine(2.0)
    theta = wbar * t - a / (TWO_PI * f) * np.cos(TWO_PI * f * t)
    ns = _grid(2.0)
    sensor = ToothSensor(teeth, stamp=stamp)
    m = measure(sensor, t, theta, ns)
    u = deconvolve(sensor, ns, m)
    ts = ns * 1e-9
    mid = (ts > 0.2) & (ts < 1.8)  # the filter's and the record's ends left out
    _, amp_m, ph_m = _fit(ts[mid], m[mid], f)
    mean_u, amp_u, ph_u = _fit(ts[mid], u[mid], f)
    assert amp_m < 0.9 * a  # the case attenuates
    assert amp_u == pytest.approx(a, rel=amp_tol)
    assert abs(ph_u) < phase_tol
    assert stamp == "middle" or abs(ph_m) > 0.4
    assert mean_u == pytest.approx(wbar, rel=1e-4)


def test_deconvolve_keeps_the_blind_start_and_bounds_the_noise() -> None:
    """From rest the first samples read 0 (no two edges yet): returned as measured. Without
    jitter the inversion removes the tooth average's bias (over 5 ms means, 4.8x here); with
    2 us of edge jitter on 12 teeth the noise dominates that bias, and the inversion
    amplifies it in its pass band by at most 1.5x (1.34x here), its sample-to-sample noise
    not at all (the low pass): it pays where the bias exceeds the noise (docs/model.md)."""
    t = _fine(1.0)
    w_true = 150.0 * (1.0 - np.exp(-t / 0.2))  # a run-up from rest: w'' = -w'/tau
    theta = np.concatenate([[0.0], np.cumsum(0.5 * (w_true[1:] + w_true[:-1]) * np.diff(t))])
    ns = _grid(1.0)
    ts = ns * 1e-9
    truth = np.interp(ts, t, w_true)
    clean = measure(ToothSensor(12), t, theta, ns)
    noisy = measure(ToothSensor(12, jitter_s=2e-6, seed=3), t, theta, ns)
    blind = clean == 0
    assert blind[:5].all() and not blind[-100:].any()
    u_clean = deconvolve(ToothSensor(12), ns, clean)
    u_noisy = deconvolve(ToothSensor(12), ns, noisy)
    assert np.array_equal(u_clean[blind], clean[blind])
    sel = (ts > 0.1) & (ts < 0.9)
    err = lambda w: float(np.sqrt(np.mean(((w - truth)[sel][:795].reshape(-1, 5).mean(1)) ** 2)))  # noqa: E731
    assert err(u_clean) < 0.25 * err(clean)
    assert err(u_noisy) < 1.5 * err(noisy)
    assert np.std(np.diff(u_noisy[sel])) < 1.5 * np.std(np.diff(noisy[sel]))


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"cutoff_hz": 600.0}, "cutoff"), ({"cutoff_hz": 0.0}, "cutoff")])
def test_deconvolve_bad_arguments(kwargs: dict, match: str) -> None:
    ns = _grid(0.1)
    with pytest.raises(ValueError, match=match):
        deconvolve(ToothSensor(60), ns, np.full(ns.size, 50.0), **kwargs)
    with pytest.raises(ValueError, match="equal length"):
        deconvolve(ToothSensor(60), ns, np.full(ns.size - 1, 50.0))
    with pytest.raises(ValueError, match="finite"):
        deconvolve(ToothSensor(60), ns, np.r_[np.full(ns.size - 1, 50.0), np.nan])
    with pytest.raises(ValueError, match="increase"):
        deconvolve(ToothSensor(60), ns[::-1].copy(), np.full(ns.size, 50.0))
