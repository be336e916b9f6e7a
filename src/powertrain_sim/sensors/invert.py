"""The speed a tooth-timed measurement came from: the sensor model inverted (docs/model.md,
"Speed sensors", "Inverting the tooth average").

A tooth-timed speed is a one-period moving average of the true speed, resampled (``tooth``).
Driving the model with it as if it were the instantaneous speed leaves a bias of about
T^2 w'' / 24 (T the tooth period) and a shifted start. ``deconvolve`` finds a speed u on
the sample grid whose measurement S[u] is the recorded one, by the fixed-point iteration

    u_0 = m,    u_{k+1} = u_k + L(m - S[u_k])

(van Cittert's), with S the ``measure`` of the angle of u (u linear between samples, as the
model's kernel takes its input) and L a zero-phase low pass. The low pass keeps the edge
jitter out of the correction: unfiltered, every iteration amplifies the per-tooth noise
(measured on the truth bags: 1 iteration halves the error, 10 double it), while the bias
it corrects lies at the input's frequencies (tens of Hz). Samples before the first
measured one (no two edges yet; inside S taken as a ramp from rest, w_first (t/t_first)^2)
and the last ``TAIL`` samples (their periods end past the record) are returned as they came.
"""

from __future__ import annotations

import numpy as np
from scipy.signal import butter, sosfiltfilt

from .tooth import ANGLE_POINTS, ToothSensor, measure

SUBSTEPS = ANGLE_POINTS  # angle points per sample interval for the inverse interpolation of S
ITERATIONS = 3
CUTOFF_HZ = 100.0
TAIL = 5


def angle_of(t_s: np.ndarray, speed: np.ndarray, phase_rad: float = 0.0,
             substeps: int = SUBSTEPS) -> tuple[np.ndarray, np.ndarray]:
    """The angle of a speed linear between its samples, on ``substeps`` points an interval:
    (t, theta), theta(t_0) = phase_rad (exact: the trapezoid of a piecewise-linear speed)."""
    t = np.asarray(t_s, dtype=np.float64)
    tf = np.interp(np.arange((t.size - 1) * substeps + 1) / substeps, np.arange(t.size), t)
    wf = np.interp(tf, t, speed)
    theta = phase_rad + np.concatenate([[0.0], np.cumsum(0.5 * (wf[1:] + wf[:-1]) * np.diff(tf))])
    return tf, theta


def deconvolve(sensor: ToothSensor, stamps_ns: np.ndarray, measured: np.ndarray,
               iterations: int = ITERATIONS, cutoff_hz: float = CUTOFF_HZ,
               phase_rad: float = 0.0) -> np.ndarray:
    """The speed (rad/s) at ``stamps_ns`` whose tooth-timed measurement is ``measured``
    (see the module doc). ``phase_rad``: the wheel's angle at the first stamp relative to
    a tooth (unknown on a vehicle; its effect on the result is small, docs/model.md)."""
    ns = np.asarray(stamps_ns, dtype=np.int64)
    m = np.asarray(measured, dtype=np.float64)
    if ns.ndim != 1 or ns.shape != m.shape or ns.size < 8:
        raise ValueError("stamps_ns and measured must be 1-D of equal length >= 8")
    if not np.all(np.isfinite(m)) or np.any(m < 0):
        raise ValueError("measured must be finite and >= 0 (a tooth sensor sees no direction)")
    if np.any(np.diff(ns) <= 0):
        raise ValueError("stamps_ns must increase")
    rel = ns - ns[0]
    t = rel * 1e-9
    rate = 1.0 / float(np.median(np.diff(t)))
    if not 0 < cutoff_hz < 0.5 * rate:
        raise ValueError(f"cutoff {cutoff_hz!r} Hz: must be inside (0, {0.5 * rate:g}) Hz")
    sos = butter(2, cutoff_hz, fs=rate, output="sos")
    first = int(np.argmax(m > 0)) if np.any(m > 0) else m.size
    keep = np.zeros(m.size, dtype=bool)
    keep[:first] = True
    keep[max(first, m.size - TAIL):] = True
    u = m.copy()
    if 0 < first < m.size:  # the blind start, for S only: a ramp from rest (returned as measured)
        u[:first] = m[first] * (t[:first] / t[first]) ** 2
    for _ in range(iterations):
        tf, theta = angle_of(t, np.maximum(u, 0.0), phase_rad)
        d = m - measure(sensor, tf, theta, rel)
        d[keep] = 0.0
        u = u + sosfiltfilt(sos, d)
    u[keep] = m[keep]
    return u
