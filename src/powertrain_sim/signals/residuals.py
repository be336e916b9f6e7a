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

from dataclasses import dataclass, field

import numpy as np

#: how far back (s) estimates are kept for measured samples that arrive after them
KEEP_S = 1.0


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


def _cat(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return b if a.size == 0 else np.concatenate([a, b])


class ResidualTracker:
    """Measured minus estimated speed, and its windowed RMS over ``window_s``."""

    def __init__(self, window_s: float = 0.2) -> None:
        if not window_s > 0:
            raise ValueError(f"residual window must be > 0 s, got {window_s!r}")
        self.window_ns = round(window_s * 1e9)
        self._est_ns = np.empty(0, np.int64)
        self._est_w = np.empty(0)
        self._meas_ns = np.empty(0, np.int64)  # measured, not yet covered by the estimate
        self._meas_w = np.empty(0)
        self._win_ns = np.empty(0, np.int64)  # residuals within the window of the last
        self._win_sq = np.empty(0)
        self.seen = False  # a measured sample has arrived
        self.late = 0  # measured samples that got no residual
        self.count = 0  # residuals computed
        self.last_rms: float | None = None

    def add_estimates(self, stamps_ns: np.ndarray, omega: np.ndarray) -> Residuals:
        """Estimated speeds at frame stamps (ns, increasing within the call)."""
        ns = np.asarray(stamps_ns, dtype=np.int64)
        if ns.size == 0:
            return Residuals()
        w = np.asarray(omega, dtype=np.float64)
        if self._est_ns.size and ns[0] < self._est_ns[-1]:  # time went back: start over
            self._est_ns, self._est_w = np.empty(0, np.int64), np.empty(0)
            self.late += self._meas_ns.size
            self._meas_ns, self._meas_w = np.empty(0, np.int64), np.empty(0)
        self._est_ns, self._est_w = _cat(self._est_ns, ns), _cat(self._est_w, w)
        out = self._resolve() if self.seen else Residuals()
        self._trim()
        return out

    def add_measured(self, stamps_ns: np.ndarray, omega: np.ndarray) -> Residuals:
        """Measured speeds at their stamps (ns)."""
        ns = np.asarray(stamps_ns, dtype=np.int64)
        if ns.size == 0:
            return Residuals()
        w = np.asarray(omega, dtype=np.float64)
        self.seen = True
        order = np.argsort(ns, kind="stable")
        ns, w = ns[order], w[order]
        ok = np.isfinite(w)
        self.late += int((~ok).sum())
        if self._est_ns.size:  # older than every kept estimate: nothing to compare with
            old = ns < self._est_ns[0]
            self.late += int((old & ok).sum())
            ok &= ~old
        self._meas_ns, self._meas_w = _cat(self._meas_ns, ns[ok]), _cat(self._meas_w, w[ok])
        order = np.argsort(self._meas_ns, kind="stable")
        self._meas_ns, self._meas_w = self._meas_ns[order], self._meas_w[order]
        return self._resolve()

    def _resolve(self) -> Residuals:
        if self._meas_ns.size == 0 or self._est_ns.size == 0:
            return Residuals()
        n = int(np.searchsorted(self._meas_ns, self._est_ns[-1], side="right"))
        if n == 0:
            return Residuals()
        ns, w = self._meas_ns[:n], self._meas_w[:n]
        self._meas_ns, self._meas_w = self._meas_ns[n:], self._meas_w[n:]
        keep = ns >= self._est_ns[0]
        self.late += int((~keep).sum())
        ns, w = ns[keep], w[keep]
        if ns.size == 0:
            return Residuals()
        base = self._est_ns[0]
        est = np.interp((ns - base).astype(np.float64), (self._est_ns - base).astype(np.float64),
                        self._est_w)
        r = w - est
        return self._windowed(ns, r)

    def _windowed(self, ns: np.ndarray, r: np.ndarray) -> Residuals:
        all_ns, all_sq = _cat(self._win_ns, ns), _cat(self._win_sq, r * r)
        csum = np.concatenate([[0.0], np.cumsum(all_sq)])
        k0 = self._win_ns.size
        idx = np.arange(k0, all_ns.size)
        start = np.searchsorted(all_ns, all_ns[idx] - self.window_ns, side="right")
        rms = np.sqrt(np.maximum(csum[idx + 1] - csum[start], 0.0) / (idx + 1 - start))
        first = int(np.searchsorted(all_ns, all_ns[-1] - self.window_ns, side="right"))
        self._win_ns, self._win_sq = all_ns[first:], all_sq[first:]
        self.count += int(ns.size)
        self.last_rms = float(rms[-1])
        return Residuals(ns, r, rms)

    def _trim(self) -> None:
        """Keep the estimates of the last ``KEEP_S`` (and the one before the oldest pending
        measured sample, for its interpolation)."""
        cut = self._est_ns[-1] - int(KEEP_S * 1e9)
        if self._meas_ns.size:
            cut = min(cut, int(self._meas_ns[0]))
        i = max(0, int(np.searchsorted(self._est_ns, cut, side="right")) - 1)
        if i > 0:
            self._est_ns, self._est_w = self._est_ns[i:], self._est_w[i:]

    def finish(self) -> None:
        """The input ended: measured samples beyond the last estimate get no residual."""
        self.late += self._meas_ns.size
        self._meas_ns, self._meas_w = np.empty(0, np.int64), np.empty(0)
