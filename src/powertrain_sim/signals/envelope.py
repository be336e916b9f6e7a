"""Envelope of an oscillating signal by the Hilbert transform (analytic signal magnitude)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.signal import hilbert


@dataclass(frozen=True)
class Envelope:
    """|x + i H[x]| at the samples t (s), and its maximum ``peak`` at ``t_peak``."""

    t: np.ndarray
    envelope: np.ndarray
    t_peak: float
    peak: float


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
