"""Envelopes of an oscillating signal: peak-hold (the report's) and Hilbert (for reference).

Why peak-hold for dtheta01: the Hilbert envelope |x + i H[x]| is the amplitude of a
narrow-band signal. dtheta01 over a start-up is broadband (stage I/II impacts put sharp
corners into it), and there the analytic signal's magnitude overshoots: on the bundled
start-up its maximum is 362 rpm while the largest sample is 284 rpm. A peak-hold envelope,
the largest |x| within a centred hold window, is bounded by the signal's own peak by
construction (``peak == max |x|`` exactly), follows the swing's decay and reads as the
"amplitude" an NVH engineer quotes. The hold window is one period of the slowest mode of
interest (the 12 Hz stage-I clutch mode: 83 ms), so that one swing's peak bridges the
zero crossings around it without merging swings further apart than that.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import maximum_filter1d
from scipy.signal import hilbert


@dataclass(frozen=True)
class Envelope:
    """The envelope at the samples t (s), and its maximum ``peak`` at ``t_peak``;
    ``method`` "peak-hold" (with ``hold_s``) or "hilbert"."""

    t: np.ndarray
    envelope: np.ndarray
    t_peak: float
    peak: float
    method: str = "hilbert"
    hold_s: float = 0.0


def hilbert_envelope(t: np.ndarray, x: np.ndarray) -> Envelope:
    """Envelope of x(t) (uniform samples). The signal is taken as it is, not de-meaned:
    for dtheta01 over a start-up the mean is near zero (theta01 ends near where it began),
    and a de-meaned envelope would hide a one-sided swing."""
    x = np.asarray(x, dtype=np.float64)
    if x.size < 2:
        raise ValueError("the envelope needs at least two samples")
    env = np.abs(hilbert(x))
    i = int(np.argmax(env))
    return Envelope(np.asarray(t), env, float(t[i]), float(env[i]))


def peak_hold_envelope(t: np.ndarray, x: np.ndarray, hold_s: float) -> Envelope:
    """max |x| over a window of ``hold_s`` centred on each sample (samples need not be
    uniform: the window is counted in samples at the median step). Never above max |x|,
    never below |x|; the peak is the largest sample and its time."""
    t = np.asarray(t, dtype=np.float64)
    a = np.abs(np.asarray(x, dtype=np.float64))
    if a.size < 2:
        raise ValueError("the envelope needs at least two samples")
    if not hold_s > 0:
        raise ValueError(f"hold window must be > 0 s, got {hold_s!r}")
    dt = float(np.median(np.diff(t)))
    size = max(1, 2 * round(hold_s / dt / 2) + 1)  # odd: centred
    env = maximum_filter1d(a, size=size, mode="nearest")
    i = int(np.argmax(a))
    return Envelope(t, env, float(t[i]), float(a[i]), "peak-hold", size * dt)
