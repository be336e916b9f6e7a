"""Time-frequency content of a sweep (Figs. 9-11): the STFT of theta(t) and how strong its
super- and sub-harmonic orders q Omega(t) are against the primary order q = 1 (Sec. 7)."""

from __future__ import annotations

import math

import numpy as np
from scipy.signal import ShortTimeFFT
from scipy.signal.windows import gaussian

from .sweep import SweepResult

OMEGA_MAX = 4.0  # response frequencies kept (rad per unit time; omega1 = 1)


def window_span(alpha: float) -> float:
    """sqrt(2 pi / |alpha|): the time over which the sweep drifts by its own resolution."""
    return math.sqrt(2.0 * math.pi / abs(alpha))


def spectrogram(r: SweepResult, span: float | None = None
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """|STFT| of theta - mean: (excitation Omega of each frame, response omega, magnitude).

    Gaussian window of standard deviation span / 4, truncated at +-3 standard deviations;
    default span ``window_span(alpha)``. Frames are kept where they lie inside the sweep.
    """
    dt = float(r.t[1] - r.t[0])
    n_win = max(16, int(1.5 * (span or window_span(r.alpha)) / dt))
    mfft = max(n_win, int(2.0 * math.pi / (0.01 * dt)))  # bins of 0.01 rad per unit time
    stft = ShortTimeFFT(gaussian(n_win, n_win / 6.0), hop=max(1, n_win // 16), fs=1.0 / dt,
                        mfft=mfft, scale_to="magnitude")
    x = r.theta - r.theta.mean()
    mag = np.abs(stft.stft(x))
    t_frames = stft.t(x.size)
    keep = (t_frames >= r.t[0]) & (t_frames <= r.t[-1])
    w = 2.0 * np.pi * stft.f
    rows = w <= OMEGA_MAX
    return r.omega_start + r.alpha * t_frames[keep], w[rows], mag[np.ix_(rows, keep)]


SIDE_ORDERS = (1 / 3, 1 / 2, 2.0, 3.0, 4.0)  # sub- and super-harmonic orders q counted


def harmonic_ratio(r: SweepResult, span: float | None = None,
                   orders: tuple[float, ...] = SIDE_ORDERS) -> float:
    """Energy along the lines omega = q Omega(t), q in ``orders``, over the energy along the
    primary line q = 1; "along" = within 3 window bandwidths (12 / span). Horizontal lines
    (free vibration after the resonance) count only where they cross these lines."""
    span = span or window_span(r.alpha)
    big, w, mag = spectrogram(r, span)
    band = 12.0 / span
    energy = mag**2 * (w[:, None] > band)  # the slowly moving mean left out
    primary = np.abs(w[:, None] - big[None, :]) <= band
    side = np.zeros_like(primary)
    for q in orders:
        side |= np.abs(w[:, None] - q * big[None, :]) <= band
    return float(energy[side & ~primary].sum() / energy[primary].sum())
