"""Rattle episodes: the windowed rattle of a gear pair above its WARN threshold for a while.

An episode of pair 2-3 or 3-4 begins when its windowed rattle (``signals.window``) rises
above ``threshold`` (the node's ``rattle_warn_pct``) and is confirmed once it has stayed
above ``release`` x threshold for ``min_s`` (the node's ``episode_min_s``): a "start"
event then, stamped at the confirmation and naming the rise as its start. It ends at the
first row below ``release`` x threshold (the same hysteresis as /diagnostics): an "end"
event with its duration, the peak and mean of the windowed rattle over its rows, the
engine speed range and the dominant order (the ``signals.orders`` name with the largest
mean amplitude over the order columns inside the episode). A rise that falls back before
``min_s`` is no episode. Used by the live monitor and by ``analyze`` alike.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from .inputs import RPM
from .orders import NAMES, OrderColumn

PAIRS = ("23", "34")
#: a level is left only below this fraction of the threshold that set it
RELEASE = 0.9


@dataclass(frozen=True)
class EpisodeEvent:
    """A rattle episode's start (``phase`` "start": values so far) or end (its summary)."""

    pair: str
    phase: str
    t_start: float
    t_event: float
    peak_pct: float
    mean_pct: float
    speed_min_rpm: float
    speed_max_rpm: float
    dominant_order: str

    @property
    def kind(self) -> str:
        """The event's name on driveline/events."""
        return f"rattle episode {self.phase}"

    @property
    def message(self) -> str:
        return (f"gear pair {self.pair[0]}-{self.pair[1]} rattle episode {self.phase}s "
                f"(peak {self.peak_pct:.1f} %)")

    def to_json(self) -> dict[str, float | str]:
        """The event as named quantities (SI, rpm and % where the name says so)."""
        return {"pair": self.pair, "t_start_s": self.t_start, "t_event_s": self.t_event,
                "duration_s": self.t_event - self.t_start, "peak_rattle_pct": self.peak_pct,
                "mean_rattle_pct": self.mean_pct, "speed_min_rpm": self.speed_min_rpm,
                "speed_max_rpm": self.speed_max_rpm, "dominant_order": self.dominant_order}


@dataclass
class _Run:
    t_start: float
    confirmed: bool = False
    peak: float = -np.inf
    total: float = 0.0
    n: int = 0
    w_min: float = np.inf
    w_max: float = -np.inf
    osum: np.ndarray = field(default_factory=lambda: np.zeros(len(NAMES)))  # order columns
    ocnt: np.ndarray = field(default_factory=lambda: np.zeros(len(NAMES)))  # inside, so far

    def add(self, r: np.ndarray, w: np.ndarray) -> None:
        if r.size == 1:  # the live node's usual row: the same bits as the cumsum below
            v, wv = float(r[0]), float(w[0])
            self.peak, self.total, self.n = max(self.peak, v), self.total + v, self.n + 1
            self.w_min, self.w_max = min(self.w_min, wv), max(self.w_max, wv)
            return
        self.peak = max(self.peak, float(r.max()))
        # sequential (cumsum), not pairwise: the same bits however the rows were split
        self.total = float(np.cumsum(np.concatenate(([self.total], r)))[-1])
        self.n += r.size
        self.w_min, self.w_max = min(self.w_min, float(w.min())), max(self.w_max, float(w.max()))

    def event(self, pair: str, phase: str, t: float) -> EpisodeEvent:
        """The event with its dominant order still to be filled in (``_dominant``)."""
        return EpisodeEvent(pair, phase, self.t_start, t, self.peak, self.total / max(self.n, 1),
                            self.w_min / RPM, self.w_max / RPM, "none")

    def take(self, cols: list[OrderColumn], t_event: float = np.inf) -> tuple[np.ndarray, np.ndarray]:
        """Sums and counts of the columns inside the run known by t_event (the run's own
        arrays where none is: a copy only when one adds, as most rows bring no column)."""
        s, c = self.osum, self.ocnt
        for col in cols:
            if col.t >= self.t_start and col.t_ready <= t_event:
                if s is self.osum:
                    s, c = s.copy(), c.copy()
                ok = np.isfinite(col.amplitude)
                s[ok] += col.amplitude[ok]
                c[ok] += 1
        return s, c


def _dominant(s: np.ndarray, c: np.ndarray) -> str:
    if not np.any(c > 0):
        return "none"
    mean = np.where(c > 0, s / np.maximum(c, 1), -np.inf)
    return NAMES[int(np.argmax(mean))]


class EpisodeDetector:
    """Feed rows (t, rattle_23, rattle_34, omega0) and the order columns that came with
    them, in time order; any split into calls gives the same events."""

    def __init__(self, threshold_pct: float = 30.0, min_s: float = 0.5) -> None:
        if not (threshold_pct > 0 and min_s >= 0):
            raise ValueError("episodes: need threshold > 0 and min_s >= 0")
        self.threshold, self.min_s = float(threshold_pct), float(min_s)
        self.reset()

    def reset(self) -> None:
        """Forget runs in progress (an episode open now is dropped without an end event)."""
        self._runs: dict[str, _Run | None] = dict.fromkeys(PAIRS)

    @property
    def active(self) -> dict[str, bool]:
        """Per pair: a confirmed episode is open now."""
        return {p: r is not None and r.confirmed for p, r in self._runs.items()}

    def update(self, t: np.ndarray, r23: np.ndarray, r34: np.ndarray, omega0: np.ndarray,
               cols: list[OrderColumn] | None = None) -> list[EpisodeEvent]:
        """The events of these rows, in time order. ``cols``: the order columns finished
        with these rows (their amplitudes count towards the episodes they fall in: window
        centre after the start, finished by the event)."""
        cols = cols or []
        pending: list[tuple[_Run, EpisodeEvent]] = []
        low = RELEASE * self.threshold
        for pair, r in zip(PAIRS, (r23, r34), strict=True):
            run = self._runs[pair]
            if r.size == 0:
                continue
            # the live node's one row as a float: numpy's reductions cost ~1.5 us a call
            hi, lo = (float(r[0]),) * 2 if r.size == 1 else (float(r.max()), float(r.min()))
            if run is None and hi <= self.threshold:
                continue  # the usual row: quiet
            if run is not None and run.confirmed and lo >= low:
                run.add(r, omega0)  # the usual row of an episode: it goes on
                continue
            for i in range(r.size):  # a crossing in these rows: row by row
                run = self._row(pair, run, float(t[i]), r[i:i + 1], omega0[i:i + 1], low, pending)
            self._runs[pair] = run
        out = [replace(ev, dominant_order=_dominant(*run.take(cols, ev.t_event)))
               for run, ev in pending]
        for run in self._runs.values():  # the rest of the columns, towards the open runs
            if run is not None:
                run.osum, run.ocnt = run.take(cols)
        out.sort(key=lambda e: e.t_event)
        return out

    def _row(self, pair: str, run: _Run | None, t: float, r: np.ndarray, w: np.ndarray,
             low: float, out: list[tuple[_Run, EpisodeEvent]]) -> _Run | None:
        v = float(r[0])
        if run is None:
            if v > self.threshold:
                run = _Run(t)
                run.add(r, w)
            return run
        if v < low:
            if run.confirmed:
                out.append((run, run.event(pair, "end", t)))
            return None
        run.add(r, w)
        if not run.confirmed and t - run.t_start >= self.min_s:
            run.confirmed = True
            out.append((run, run.event(pair, "start", t)))
        return run

    def close(self, t: float) -> list[EpisodeEvent]:
        """The input has ended at t: open episodes end here (for a recording's summary)."""
        out = [replace(run.event(p, "end", t), dominant_order=_dominant(run.osum, run.ocnt))
               for p, run in self._runs.items() if run is not None and run.confirmed]
        self.reset()
        return out


def detect_episodes(t: np.ndarray, r23: np.ndarray, r34: np.ndarray, omega0: np.ndarray,
                    cols: list[OrderColumn], threshold_pct: float = 30.0,
                    min_s: float = 0.5) -> list[EpisodeEvent]:
    """The episodes of a whole recording (windowed rattle per row, the order columns):
    their end events, an episode still open at the last row ended there."""
    det = EpisodeDetector(threshold_pct, min_s)
    events = [e for e in det.update(t, r23, r34, omega0, cols) if e.phase == "end"]
    return events + (det.close(float(t[-1])) if t.size else [])
