"""Spectrograms by the short-time Fourier transform, and engine-order tracks read from them.

Amplitudes are those of a sinusoid (``ShortTimeFFT`` one-sided, doubled, scaled to
magnitude: a sine of amplitude A at a bin frequency reads A), in the signal's unit, so
that dB values are "dB re 1 <unit>" amplitude.

Default settings, chosen for a start-up: a Hann window of 0.128 s (128 samples at 1 kHz;
resolution fs/nperseg = 7.8 Hz, so the 12 Hz and 52 Hz clutch modes are apart, and near
the best length 1/sqrt(rate) for an order-2 line sweeping ~60 Hz/s in the run-up), hop
1/8 of it (87.5 % overlap, 16 ms), FFT zero-padded to 4x the window (interpolated
frequency grid, 1.95 Hz at 1 kHz). Only slices whose window lies wholly inside the signal
are kept, so there is no edge smear from zero padding.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TypedDict

import numpy as np

TWO_PI = 2.0 * np.pi


@dataclass(frozen=True)
class StftSettings:
    """Window length (s), overlap (fraction of the window), FFT length as a multiple of it."""

    window_s: float = 0.128
    overlap: float = 0.875
    zero_pad: int = 4

    def __post_init__(self) -> None:
        if not self.window_s > 0:
            raise ValueError(f"STFT window must be > 0 s, got {self.window_s!r}")
        if not 0.0 <= self.overlap < 1.0:
            raise ValueError(f"STFT overlap must be in [0, 1), got {self.overlap!r}")
        if not (isinstance(self.zero_pad, int) and self.zero_pad >= 1):
            raise ValueError(f"STFT zero padding must be an integer >= 1, got {self.zero_pad!r}")

    def samples(self, fs: float) -> tuple[int, int, int]:
        """(window, hop, FFT length) in samples at rate fs."""
        nperseg = max(8, round(self.window_s * fs))
        hop = max(1, round(nperseg * (1.0 - self.overlap)))
        return nperseg, hop, nperseg * self.zero_pad


class StftDescription(TypedDict):
    """``Spectrogram.describe()``: the STFT's settings as the report's JSON lists them."""

    window: str
    window_s: float
    nperseg: int
    hop: int
    overlap: float
    nfft: int
    resolution_hz: float
    bin_hz: float


@dataclass(frozen=True)
class Spectrogram:
    """``amplitude[i, j]``: sinusoid amplitude at frequency f[i] (Hz) in the window centred at
    t[j] (s); ``resolution_hz`` = fs / window length (the Hann main lobe is 2x that wide)."""

    t: np.ndarray
    f: np.ndarray
    amplitude: np.ndarray
    unit: str
    fs: float
    nperseg: int
    hop: int
    nfft: int

    @property
    def resolution_hz(self) -> float:
        """The frequency resolution of one bin (Hz)."""
        return self.fs / self.nperseg

    def db(self, ref: float = 1.0) -> np.ndarray:
        """20 log10(amplitude / ref), floored at 1e-12 ref (no -inf)."""
        return 20.0 * np.log10(np.maximum(self.amplitude / ref, 1e-12))

    def describe(self) -> StftDescription:
        """The settings and resolution, for plots and reports."""
        return {"window": "hann", "window_s": self.nperseg / self.fs, "nperseg": self.nperseg,
                "hop": self.hop, "overlap": 1.0 - self.hop / self.nperseg, "nfft": self.nfft,
                "resolution_hz": self.resolution_hz, "bin_hz": self.fs / self.nfft}


def spectrogram(x: np.ndarray, fs: float, settings: StftSettings | None = None, t0: float = 0.0,
                unit: str = "") -> Spectrogram:
    """STFT amplitude of a uniformly sampled signal x (first sample at t0, rate fs)."""
    settings = settings or StftSettings()
    nperseg, hop, nfft = settings.samples(fs)
    x = np.asarray(x, dtype=np.float64)
    if x.size < nperseg:
        raise ValueError(f"signal of {x.size} samples is shorter than the STFT window "
                         f"({nperseg} samples = {nperseg / fs:g} s)")
    # scipy.signal imported here: it costs ~1 s, and the live path and `estimate` import this
    # module for its settings and never call the STFT
    from scipy.signal import ShortTimeFFT
    from scipy.signal.windows import get_window

    sft = ShortTimeFFT(get_window("hann", nperseg), hop, fs, fft_mode="onesided2X", mfft=nfft,
                       scale_to="magnitude")
    p0, p1 = sft.lower_border_end[1], sft.upper_border_begin(x.size)[1]
    p1 = max(p1, p0 + 1)
    s = sft.stft(x, p0=p0, p1=p1)
    return Spectrogram(t0 + sft.t(x.size, p0=p0, p1=p1), sft.f, np.abs(s), unit, fs,
                       nperseg, hop, nfft)


@dataclass(frozen=True)
class OrderTrack:
    """Amplitude of engine order ``order`` per STFT slice: at time t (s), engine speed
    ``speed_rpm``; NaN where the order lies below 2 resolution bins or above Nyquist."""

    order: float
    t: np.ndarray
    speed_rpm: np.ndarray
    amplitude: np.ndarray


def order_tracks(spec: Spectrogram, t: np.ndarray, omega0: np.ndarray,
                 orders: tuple[float, ...] = (2.0, 4.0, 6.0)) -> tuple[OrderTrack, ...]:
    """Order tracks from a spectrogram and the engine (flywheel) speed omega0(t) (rad/s).

    At each slice the engine speed is the mean of omega0 over the slice's window; order k
    sits at k omega0 / 2 pi. Its amplitude is the largest value within +-1 resolution bin
    of that frequency (the speed moves within a window, and the line with it).
    """
    half = spec.nperseg / spec.fs / 2.0
    csum = np.concatenate([[0.0], np.cumsum((omega0[1:] + omega0[:-1]) / 2 * np.diff(t))])
    a = np.interp(spec.t - half, t, csum)
    b = np.interp(spec.t + half, t, csum)
    w = (b - a) / (2 * half)  # window mean of omega0 (trapezoidal integral)
    tracks = []
    df = spec.f[1] - spec.f[0]
    reach = max(1, round(spec.resolution_hz / df))
    for k in orders:
        fk = k * w / TWO_PI
        centre = np.rint(fk / df).astype(int)
        amp = np.full(spec.t.size, np.nan)
        valid = (fk >= 2 * spec.resolution_hz) & (centre + reach < spec.f.size)
        for j in np.flatnonzero(valid):
            amp[j] = spec.amplitude[centre[j] - reach: centre[j] + reach + 1, j].max()
        tracks.append(OrderTrack(float(k), spec.t, w / TWO_PI * 60.0, amp))
    return tuple(tracks)


def band_track(spec: Spectrogram, f_centre: float) -> np.ndarray:
    """Per slice, the largest amplitude within +-1 resolution of ``f_centre`` (Hz): the
    clutch-mode band of the order tracks (NaN where no bin lies in it)."""
    rows = np.flatnonzero(np.abs(spec.f - f_centre) <= spec.resolution_hz)
    if rows.size == 0:
        return np.full(spec.t.size, np.nan)
    return spec.amplitude[rows].max(axis=0)
