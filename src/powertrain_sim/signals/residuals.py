"""Residuals of a measured speed against the estimate: measured minus estimated, and their
windowed RMS (docs/model.md, "Residuals").

The estimator's frames and the measured samples arrive separately and in any order (the
node gets two topics; ``estimate`` reads them from one bag). ``ResidualTracker`` keeps the
recent estimates and the measured samples that are newer than the last estimate; a measured
sample gets its residual as soon as the estimate covers its stamp, by linear interpolation
between the two frames around it (a measured stamp equal to a frame's stamp takes that
frame exactly). The windowed RMS at a residual is over the residuals stamped within
(stamp - window, stamp]. Measured samples older than every kept estimate, or stamped
before the first estimate, get none and are counted (``late``).
"""

from __future__ import annotations

import bisect
import math
from collections import deque
from dataclasses import dataclass, field

import numpy as np

#: how far back (s) estimates are kept for measured samples that arrive after them
KEEP_S = 1.0
#: a block longer than this (samples) puts in only the estimates the cut keeps: offline,
#: a tuple made and dropped a sample cost ~0.2 s of a 300 s bag's estimate
LONG_BLOCK = 64
#: measured samples held while no estimate covers them (beyond: the oldest dropped, counted)
MAX_PENDING = 100_000


@dataclass(frozen=True)
class Residuals:
    """Residuals (measured - estimated, rad/s) at the measured stamps (int64 ns), with the
    windowed RMS (rad/s) at each."""

    stamps_ns: np.ndarray = field(default_factory=lambda: np.empty(0, np.int64))
    residual: np.ndarray = field(default_factory=lambda: np.empty(0))
    rms: np.ndarray = field(default_factory=lambda: np.empty(0))

    @property
    def size(self) -> int:
        return int(self.stamps_ns.size)


def _empty(dtype: type) -> np.ndarray:
    a: np.ndarray = np.empty(0, dtype)
    a.flags.writeable = False
    return a


#: no residuals, shared (read-only): the node's every sample without a measured speed
#: made three arrays and a frozen dataclass for it, ~2.5 us each time
NO_RESIDUALS = Residuals(_empty(np.int64), _empty(np.float64), _empty(np.float64))


class ResidualTracker:
    """Measured minus estimated speed, and its windowed RMS over ``window_s``.

    Per sample in Python over deques: the node pushes one frame and one measured sample at
    a time, where numpy's per-call cost would exceed the arithmetic many times over; a
    block offline costs a few microseconds a sample."""

    def __init__(self, window_s: float = 0.2, keep_s: float = KEEP_S) -> None:
        if not window_s > 0:
            raise ValueError(f"residual window must be > 0 s, got {window_s!r}")
        self.window_ns = round(window_s * 1e9)
        self.keep_ns = round(keep_s * 1e9)
        self._est: deque[tuple[int, float]] = deque()  # (stamp ns, estimated speed)
        self._pending: list[tuple[int, float]] = []  # measured, beyond the last estimate
        self._win: deque[tuple[int, float]] = deque()  # (stamp ns, residual^2) in the window
        self._sum = 0.0
        self._adds = 0
        self.seen = False  # a measured sample has arrived
        self.late = 0  # measured samples that got no residual
        self.count = 0  # residuals computed
        self.last_rms: float | None = None

    def add_estimates(self, stamps_ns: np.ndarray, omega: np.ndarray) -> Residuals:
        """Estimated speeds at frame stamps (ns, increasing within the call)."""
        stamps = np.asarray(stamps_ns, dtype=np.int64)
        ns = stamps.tolist()  # the node's one sample: Python ints, no numpy scalars
        if not ns:
            return NO_RESIDUALS
        w = np.asarray(omega, dtype=np.float64)
        est = self._adding(ns[0])
        cut = ns[-1] - self.keep_ns
        if len(ns) > LONG_BLOCK:  # only what survives the cut below goes in
            first = max(int(np.searchsorted(stamps, cut, side="right")) - 1, 0)
            if first:
                est.clear()
                ns, w = ns[first:], w[first:]
        est.extend(zip(ns, w.tolist(), strict=True))
        return self._added(ns[-1], cut)

    def add_estimate(self, stamp_ns: int, omega: float) -> Residuals:
        """``add_estimates`` of one frame given as Python numbers (the live node's)."""
        self._adding(stamp_ns).append((stamp_ns, omega))
        return self._added(stamp_ns, stamp_ns - self.keep_ns)

    def _adding(self, first: int) -> deque[tuple[int, float]]:
        """The estimates, emptied first if ``first`` (ns) is behind them (time went back)."""
        est = self._est
        if est and first < est[-1][0]:  # start over
            est.clear()
            self.late += len(self._pending)
            self._pending.clear()
        return est

    def _added(self, last: int, cut: int) -> Residuals:
        """After estimates up to ``last`` went in: the old ones cut, the residuals ready."""
        est = self._est
        while len(est) > 1 and est[1][0] <= cut:  # keep one at or before the cut
            est.popleft()
        if not self._pending:
            return NO_RESIDUALS
        n = bisect.bisect_right(self._pending, (last, math.inf))
        if n == 0:
            return NO_RESIDUALS
        ready, self._pending = self._pending[:n], self._pending[n:]
        return self._residuals(ready)

    def add_measured(self, stamps_ns: np.ndarray, omega: np.ndarray) -> Residuals:
        """Measured speeds at their stamps (ns)."""
        ns = np.asarray(stamps_ns, dtype=np.int64).tolist()
        if not ns:
            return NO_RESIDUALS
        self.seen = True
        w = np.asarray(omega, dtype=np.float64).tolist()
        now: list[tuple[int, float]] = []
        est = self._est
        for m, v in zip(ns, w, strict=True):
            if not math.isfinite(v) or (est and m < est[0][0]):
                self.late += 1  # unusable, or older than every kept estimate
            elif est and m <= est[-1][0]:
                now.append((m, v))
            else:
                bisect.insort(self._pending, (m, v))
        if len(self._pending) > MAX_PENDING:  # no estimate for a long while: the oldest go
            drop = len(self._pending) - MAX_PENDING
            self.late += drop
            del self._pending[:drop]
        return self._residuals(now)

    def _residuals(self, samples: list[tuple[int, float]]) -> Residuals:
        est = self._est
        out_ns: list[int] = []
        out_r: list[float] = []
        out_rms: list[float] = []
        win = self._win
        for m, v in samples:
            if not est or m < est[0][0]:
                self.late += 1
                continue
            j = len(est) - 1
            while est[j][0] > m:  # from the newest: a measured sample is usually recent
                j -= 1
            t0, w0 = est[j]
            if t0 == m or j == len(est) - 1:
                e = w0
            else:
                t1, w1 = est[j + 1]
                e = w0 + (w1 - w0) * ((m - t0) / (t1 - t0))
            r = v - e
            win.append((m, r * r))
            self._sum += r * r
            self._adds += 1
            while win[0][0] <= m - self.window_ns:
                self._sum -= win.popleft()[1]
            if self._adds % 100_000 == 0:  # no drift of the running sum
                self._sum = math.fsum(sq for _, sq in win)
            out_ns.append(m)
            out_r.append(r)
            out_rms.append(math.sqrt(max(self._sum, 0.0) / len(win)))
        if not out_ns:
            return NO_RESIDUALS
        self.count += len(out_ns)
        self.last_rms = out_rms[-1]
        return Residuals(np.array(out_ns, dtype=np.int64), np.array(out_r), np.array(out_rms))

    def finish(self) -> None:
        """The input ended: measured samples beyond the last estimate get no residual."""
        self.late += len(self._pending)
        self._pending.clear()
