"""Run-ups and run-downs of an engine-speed trace: monotonic segments, the Campbell
(waterfall) matrix over engine speed and frequency, and order / mode crossings.

Segments: the speed's trend reverses where it falls ``hysteresis_rpm`` below its running
maximum (or rises that far above its running minimum); the segment ends at that extreme.
Within a segment only the slices where the speed reaches a new extreme are kept, so that a
segment's speed is strictly monotonic: an order track drawn along it cannot loop (the
cranking plateau's ripple, within the hysteresis, is no reversal). Segments spanning less
than ``min_span_rpm`` (a steady idle or cranking) are left out.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from .spectra import Spectrogram

HYSTERESIS_RPM = 25.0
MIN_SPAN_RPM = 100.0


@dataclass(frozen=True)
class Segment:
    """``index``: slices (into the speed trace) of one run-up ("up") or run-down ("down"),
    speed strictly increasing or decreasing along them."""

    direction: str
    index: np.ndarray

    def span(self, speed_rpm: np.ndarray) -> tuple[float, float]:
        s = speed_rpm[self.index]
        return float(s.min()), float(s.max())


def segments(speed_rpm: np.ndarray, hysteresis_rpm: float = HYSTERESIS_RPM,
             min_span_rpm: float = MIN_SPAN_RPM) -> list[Segment]:
    """The monotonic run-up and run-down segments of a speed trace (see module doc)."""
    v = np.asarray(speed_rpm, dtype=np.float64)
    ok = np.flatnonzero(np.isfinite(v))
    if ok.size < 2:
        return []
    bounds: list[tuple[int, int, int]] = []  # (first, last, +1 up / -1 down)
    start, direction = int(ok[0]), 0
    hi = lo = int(ok[0])  # indices of the running extremes since start
    for i in ok[1:]:
        i = int(i)
        if v[i] > v[hi]:
            hi = i
        if v[i] < v[lo]:
            lo = i
        if direction >= 0 and v[i] < v[hi] - hysteresis_rpm:
            if direction > 0 or hi > start:
                bounds.append((start, hi, 1))
            start, direction, lo = hi, -1, i
            hi = i
        elif direction <= 0 and v[i] > v[lo] + hysteresis_rpm:
            if direction < 0 or lo > start:
                bounds.append((start, lo, -1))
            start, direction, hi = lo, 1, i
            lo = i
    last = int(ok[-1])
    if last > start:
        bounds.append((start, last, direction or (1 if v[last] >= v[start] else -1)))
    out = []
    for first, end, d in bounds:
        idx = [i for i in range(first, end + 1) if np.isfinite(v[i])]
        keep, best = [], -np.inf
        for i in idx:  # new extremes only: strictly monotonic
            if d * v[i] > best:
                keep.append(i)
                best = d * v[i]
        k = np.asarray(keep, dtype=np.int64)
        if k.size >= 2 and abs(v[k[-1]] - v[k[0]]) >= min_span_rpm:
            out.append(Segment("up" if d > 0 else "down", k))
    return out


@dataclass(frozen=True)
class Campbell:
    """``amplitude[i, j]``: the STFT amplitude at frequency f[i] (Hz) and engine speed
    speed_rpm[j] (strictly increasing) over the segments of one direction: each column
    one STFT slice (a segment's new-extreme slices), columns sorted by speed; where two
    segments give (nearly) the same speed, within ``merge_rpm``, the larger amplitude."""

    direction: str
    speed_rpm: np.ndarray
    f: np.ndarray
    amplitude: np.ndarray
    unit: str

    def db(self) -> np.ndarray:
        return 20.0 * np.log10(np.maximum(self.amplitude, 1e-12))

    def edges_rpm(self) -> np.ndarray:
        """Column edges: midpoints between the speeds, the ends half a step out."""
        v = self.speed_rpm
        if v.size == 1:
            return np.array([v[0] - 1.0, v[0] + 1.0])
        mid = (v[1:] + v[:-1]) / 2
        return np.concatenate([[2 * v[0] - mid[0]], mid, [2 * v[-1] - mid[-1]]])


def campbell(spec: Spectrogram, speed_rpm: np.ndarray, segs: Sequence[Segment], direction: str,
             merge_rpm: float = 1.0) -> Campbell | None:
    """The Campbell matrix of one direction ("up" or "down"); None if it has no segment."""
    cols = [s.index for s in segs if s.direction == direction]
    if not cols:
        return None
    j = np.concatenate(cols)
    j = j[np.argsort(speed_rpm[j], kind="stable")]
    v = speed_rpm[j]
    speeds: list[float] = []
    amps: list[np.ndarray] = []
    for k, x in zip(j, v, strict=True):
        if speeds and x - speeds[-1] < merge_rpm:
            amps[-1] = np.maximum(amps[-1], spec.amplitude[:, k])
            continue
        speeds.append(float(x))
        amps.append(spec.amplitude[:, k].copy())
    return Campbell(direction, np.asarray(speeds), spec.f, np.column_stack(amps), spec.unit)


@dataclass(frozen=True)
class Crossing:
    """Engine order ``order`` meets the mode at ``f_hz`` at ``rpm`` = 60 f / k, within a
    segment of ``direction``."""

    order: float
    f_hz: float
    rpm: float
    direction: str
    label: str


def crossings(orders: Sequence[float], modes_hz: Mapping[str, Sequence[float]],
              speed_rpm: np.ndarray, segs: Sequence[Segment]) -> list[Crossing]:
    """Every (order, mode, segment) whose speed range holds 60 f / k."""
    out = []
    for seg in segs:
        lo, hi = seg.span(speed_rpm)
        for stage, fs in modes_hz.items():
            for f in fs:
                for k in orders:
                    rpm = 60.0 * f / k
                    if lo <= rpm <= hi:
                        out.append(Crossing(k, float(f), rpm, seg.direction,
                                            f"{k:g}x {f:.0f} Hz ({stage})"))
    return out
