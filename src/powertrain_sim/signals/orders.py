"""Live order tracking: the STFT columns ``analyze`` computes, one at a time, as rows arrive.

The tracker puts the rows' dtheta01 and omega0 on a uniform grid t_0 + k dt (t_0 the first
row, dt the median of the first ``PROBE`` intervals; linear interpolation as ``np.interp``,
as ``report.analyze`` does) and keeps the last nperseg + 1 grid samples. Column c (the
window centred at grid sample c = p hop, the ``ShortTimeFFT`` slice p of the same grid) is
computed once grid sample c + nperseg/2 is in (the engine speed is the trapezoidal mean of
omega0 over [t_c - T/2, t_c + T/2], as ``spectra.order_tracks`` takes it), for every
``every``-th slice: about ``rate_hz`` columns a second. Same window (Hann), scaling
(one-sided, doubled, magnitude), zero padding and bin rule as ``signals.spectra``, so a
column equals the analysis' column at the same time to rounding (tested).

Amplitudes (rad/s of dtheta01) at engine orders 2, 4, 6 (largest bin within +-1 resolution
of k f_engine, NaN below 2 resolutions or above Nyquist) and in the clutch band (largest
bin within +-1 resolution of the first clutch mode, ``clutch_band_hz``). No rclpy.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._jit import njit
from ..params import DrivelineParams
from .median import median
from .spectra import TWO_PI, StftSettings

ORDERS = (2.0, 4.0, 6.0)
NAMES = ("order_2", "order_4", "order_6", "clutch_band")
#: the topic (relative name) and its message: sensor_msgs/JointState, one "joint" per
#: NAMES entry, position = amplitude of dtheta01 (rpm, NaN: out of range), velocity = the
#: frequency it was read at (Hz), effort = the engine speed (rpm, the same in each);
#: stamped with the window's centre time
ORDERS_TOPIC = "driveline/orders"
PROBE = 16  # intervals that set the grid step

# state: t0, dt, next grid index, previous row (t, x, w), has previous
_T0, _DT, _NEXT, _TP, _XP, _WP, _HAS = range(7)


def clutch_band_hz(params: DrivelineParams) -> float:
    """The first clutch (torsional) mode of the linearised model, stage I damper (Hz)."""
    from ..models.fourdof import modes

    return float(next(f for f in modes(params, "I").frequencies_hz if f > 0.0))


@njit(cache=True, error_model="numpy")
def _fill(t: np.ndarray, x: np.ndarray, w: np.ndarray, start: int, state: np.ndarray,
          rx: np.ndarray, rw: np.ndarray, half: int, step: int) -> int:
    """Grid samples of rows start..; returns the row to resume at once a column is ready
    (its grid sample is state[_NEXT] - 1), or t.size when the rows are used up."""
    size = rx.shape[0]
    for i in range(start, t.shape[0]):
        ti = t[i]
        if state[_HAS] > 0 and ti <= state[_TP]:  # time went back: a new grid from here
            state[_HAS] = 0.0
        if state[_HAS] == 0.0:
            state[_T0], state[_NEXT] = ti, 0.0
            state[_TP], state[_XP], state[_WP] = ti, x[i], w[i]
        tp, xp, wp = state[_TP], state[_XP], state[_WP]
        while True:
            k = int(state[_NEXT])
            g = state[_T0] + state[_DT] * k
            if g > ti:
                break
            if g == tp or state[_HAS] == 0.0:
                gx, gw = xp, wp
            elif g == ti:
                gx, gw = x[i], w[i]
            else:  # np.interp's formula
                gx = (x[i] - xp) / (ti - tp) * (g - tp) + xp
                gw = (w[i] - wp) / (ti - tp) * (g - tp) + wp
            rx[k % size], rw[k % size] = gx, gw
            state[_NEXT] = k + 1.0
            state[_HAS] = 1.0
            c = k - half
            if c >= half and c % step == 0:
                return i  # resume with this row: its later grid samples are still to come
        state[_TP], state[_XP], state[_WP], state[_HAS] = ti, x[i], w[i], 1.0
    return t.shape[0]


@dataclass(frozen=True)
class OrderColumn:
    """One tracked STFT column: window centre t (s, model time), engine speed (window mean,
    rpm), and per ``NAMES`` the amplitude of dtheta01 (rad/s; NaN: out of range) and the
    frequency it was read at (Hz); ``t_ready``: the row that completed it (s)."""

    t: float
    speed_rpm: float
    amplitude: np.ndarray
    frequency: np.ndarray
    t_ready: float = np.nan

    def dominant(self) -> str | None:
        """The name with the largest amplitude, or None if none is valid."""
        if not np.any(np.isfinite(self.amplitude)):
            return None
        return NAMES[int(np.nanargmax(self.amplitude))]


class OrderTracker:
    """Feed rows (time, dtheta01, omega0) in order; ``update`` returns the finished columns."""

    def __init__(self, clutch_hz: float, settings: StftSettings | None = None,
                 rate_hz: float = 15.0) -> None:
        if not (np.isfinite(rate_hz) and rate_hz > 0):
            raise ValueError(f"order tracking rate must be > 0 Hz, got {rate_hz!r}")
        self.settings = settings or StftSettings()
        self.clutch_hz = float(clutch_hz)
        self.rate_hz = float(rate_hz)
        self._held: list[np.ndarray] = []  # rows before the grid step is known
        self._state = np.zeros(7)
        self._ready = False

    def reset(self) -> None:
        """Forget the grid and the buffer (the next rows start a new one)."""
        self.__init__(self.clutch_hz, self.settings, self.rate_hz)  # type: ignore[misc]

    def _start(self, t: np.ndarray) -> None:
        dt = median(np.diff(t))
        fs = 1.0 / dt
        n, hop, nfft = self.settings.samples(fs)
        self.fs, self.nperseg, self.hop, self.nfft = fs, n, hop, nfft
        self.half = n // 2
        self.every = max(1, round(fs / hop / self.rate_hz))
        self._win = _hann(n)
        self._scale = 1.0 / self._win.sum()
        self._rx = np.zeros(n + 1)
        self._rw = np.zeros(n + 1)
        self._state[_DT] = dt
        self.df = fs / nfft
        self.resolution_hz = fs / n
        self._reach = max(1, round(self.resolution_hz / self.df))
        f = np.arange(nfft // 2 + 1) * self.df
        self._band = np.flatnonzero(np.abs(f - self.clutch_hz) <= self.resolution_hz)
        self._ready = True

    @property
    def period_s(self) -> float:
        """Time between columns once running (s)."""
        return self.every * self.hop / self.fs if self._ready else 1.0 / self.rate_hz

    def update(self, t: np.ndarray, dtheta01: np.ndarray, omega0: np.ndarray) -> list[OrderColumn]:
        """Take rows (s, rad/s, rad/s); the columns that finished with them."""
        if not self._ready:
            rows = np.column_stack([t, dtheta01, omega0]).astype(np.float64)
            self._held.append(rows)
            held = np.concatenate(self._held)
            if held.shape[0] <= PROBE or np.any(np.diff(held[:PROBE + 1, 0]) <= 0):
                if held.shape[0] > PROBE:  # time went back among the first: probe again
                    self._held = [held[PROBE:]]
                return []
            self._held = []
            self._start(held[:PROBE + 1, 0])
            t, dtheta01, omega0 = held[:, 0], held[:, 1], held[:, 2]
        c = np.ascontiguousarray  # no copy for the usual contiguous float64 rows
        tt, xx, ww = c(t, dtype=np.float64), c(dtheta01, dtype=np.float64), c(omega0, dtype=np.float64)
        out: list[OrderColumn] = []
        i = 0
        step = self.hop * self.every
        while i < tt.shape[0]:
            i = _fill(tt, xx, ww, i, self._state, self._rx, self._rw, self.half, step)
            if i < tt.shape[0]:
                out.append(self._column(int(self._state[_NEXT]) - 1, float(tt[i])))
        return out

    def _column(self, g: int, t_ready: float) -> OrderColumn:
        """The column centred at grid sample g - nperseg/2 (g the newest in the ring)."""
        n, size = self.nperseg, self.nperseg + 1
        idx = (np.arange(g - n, g + 1)) % size
        seg, wseg = self._rx[idx[:-1]], self._rw[idx]
        mag = np.abs(np.fft.rfft(seg * self._win, self.nfft)) * self._scale
        mag[1:(self.nfft + 1) // 2] *= 2.0  # one-sided, doubled (not DC, not Nyquist)
        speed = float(np.sum((wseg[1:] + wseg[:-1]) / 2.0) / n)  # trapezoidal window mean
        amp = np.full(len(NAMES), np.nan)
        freq = np.full(len(NAMES), np.nan)
        for j, k in enumerate(ORDERS):
            fk = k * speed / TWO_PI
            centre = round(fk / self.df)
            freq[j] = fk
            if fk >= 2 * self.resolution_hz and centre + self._reach < mag.size:
                amp[j] = mag[centre - self._reach: centre + self._reach + 1].max()
        if self._band.size:
            b = self._band[int(np.argmax(mag[self._band]))]
            amp[-1], freq[-1] = mag[b], b * self.df
        t = float(self._state[_T0] + self._state[_DT] * (g - self.half))
        return OrderColumn(t, speed / TWO_PI * 60.0, amp, freq, t_ready)


def encode_columns(cols: list[OrderColumn], origin_ns: int) -> tuple[np.ndarray, np.ndarray]:
    """Stamps (ns: origin + centre time) and JointState CDR rows of ``ORDERS_TOPIC``."""
    from ..bag.cdr import JointStateLayout

    if not _LAYOUT:
        _LAYOUT.append(JointStateLayout.build(NAMES))
    ns = np.array([origin_ns + round(c.t * 1e9) for c in cols], dtype=np.int64)
    rpm = 60.0 / TWO_PI
    pos = np.array([c.amplitude * rpm for c in cols])
    vel = np.array([c.frequency for c in cols])
    eff = np.array([np.full(len(NAMES), c.speed_rpm) for c in cols])
    return ns, _LAYOUT[0].encode_rows(ns, pos, vel, eff)


_LAYOUT: list = []


def _hann(n: int) -> np.ndarray:
    """scipy's periodic ("hann", fftbins) window of n samples, computed as ``get_window``
    computes it (a symmetric window of n + 1 points, the last dropped; the same bits, tested),
    so that the live path does not import scipy.signal (~1 s)."""
    fac = np.linspace(-np.pi, np.pi, n + 1)
    w = np.zeros(n + 1)
    w += 0.5
    w += 0.5 * np.cos(fac)
    return w[:-1]
