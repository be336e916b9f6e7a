"""Start-up and shut-down events: the flywheel rising from rest through idle, falling from
above idle to rest, and their summaries.

An event starts at the last frame at rest (speed below ``rest_speed``) before the speed
crosses ``idle_speed``; it ends ``window`` seconds later (the paper's 0-1.5 s start-up
window). Its summary is the paper's Table 2 quantities and the rattle metrics of Eqs.
(8)-(9) over the event window, from the same streaming accumulator as the running metrics.

A shut-down, the mirror: it starts at the last frame at or above ``idle_speed`` before the
speed falls below ``rest_speed`` and ends at that first frame at rest; its summary is
the same metrics over [t_start, t_end].
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..models import frame as F
from .inputs import RPM
from .metrics import RunningMetrics, TransientMetrics


@dataclass(frozen=True)
class StartupEvent:
    """A finished start-up: window [t_start, t_end] (s, model time) and its metrics."""

    t_start: float
    t_end: float
    metrics: TransientMetrics

    kind = "start-up"
    message = "start-up event"

    def to_json(self) -> dict[str, float | int]:
        """The event as a flat mapping of named quantities (SI, rpm where the name says so)."""
        return {"t_start_s": self.t_start, "t_end_s": self.t_end, **self.metrics.to_json()}


@dataclass(frozen=True)
class ShutdownEvent(StartupEvent):
    """A finished shut-down: [t_start, t_end] from the last frame above idle to rest."""

    kind = "shut-down"
    message = "shut-down event"


class StartupDetector:
    """Feed frames in time order; ``update`` returns the events that finished."""

    def __init__(self, b: float, rest_speed: float = 50 * RPM, idle_speed: float = 600 * RPM,
                 window: float = 1.5) -> None:
        if not (0 <= rest_speed < idle_speed and window > 0):
            raise ValueError("need 0 <= rest_speed < idle_speed and window > 0")
        self.rest_speed, self.idle_speed, self.window = rest_speed, idle_speed, window
        self._metrics = RunningMetrics(b)
        self._last_rest: float | None = None  # time of the last frame at rest
        self._start: float | None = None  # start of the event in progress
        self._buffer: list[np.ndarray] = []  # frames since the last rest, before the crossing

    @property
    def active(self) -> bool:
        """Whether a start-up window is open now."""
        return self._start is not None

    def update(self, frames: np.ndarray, sub: np.ndarray | None = None) -> list[StartupEvent]:
        """Look at the next frames; the start-up events whose window closed in them.

        ``sub``: the rows' metric records (``Block.sub``: the metrics at the integrator's
        resolution); without them each frame is one sample."""
        n = frames.shape[0]
        if self._start is None and self._last_rest is None and n and (
                (frames[0, F.OMEGA0] if n == 1 else frames[:, F.OMEGA0].min()) >= self.rest_speed):
            return []  # the live node's usual call: running, nothing to find
        if sub is not None:
            frames = np.hstack([frames, sub])  # rows travel with their records
        done: list[StartupEvent] = []
        i = 0
        while i < n:
            if self._start is None:
                i = self._seek(frames, i)
                continue
            t = frames[i:, F.T]
            end = i + int(np.searchsorted(t, self._start + self.window, side="right"))
            self._feed(frames[i:end])
            i = end
            if i < n:  # the window is complete (an empty one, after a long gap, is dropped)
                if self._metrics.n:
                    done.append(StartupEvent(self._start, self._start + self.window,
                                             self._metrics.value()))
                self._start = None
                self._last_rest = None
        return done

    def _feed(self, rows: np.ndarray) -> None:
        if rows.shape[1] > F.NCOL:
            self._metrics.update(rows[:, :F.NCOL], rows[:, F.NCOL:])
        else:
            self._metrics.update(rows)

    def _seek(self, frames: np.ndarray, i: int) -> int:
        """Look for rest, then the idle crossing; returns where to continue."""
        if self._last_rest is None and i == frames.shape[0] - 1 and frames[i, F.OMEGA0] >= self.rest_speed:
            return i + 1  # the live node's usual call: one frame, running, nothing to find
        w = frames[i:, F.OMEGA0]
        rest = np.flatnonzero(w < self.rest_speed)
        above = np.flatnonzero(w >= self.idle_speed)
        if self._last_rest is None:
            if rest.size == 0:
                return frames.shape[0]
            self._buffer = []
            j = i + int(rest[0])
            self._last_rest = float(frames[j, F.T])
            return j + 1
        # at rest before: a new rest moves the start, a crossing of idle starts the event
        first_above = int(above[0]) if above.size else None
        rest_before = rest[rest < first_above] if first_above is not None else rest
        if rest_before.size:
            j = i + int(rest_before[-1])
            self._last_rest = float(frames[j, F.T])
            self._buffer = [frames[j: i + (first_above if first_above is not None else w.size)]]
        else:
            self._buffer.append(frames[i: i + (first_above if first_above is not None else w.size)])
        if first_above is None:
            return frames.shape[0]
        self._start = self._last_rest
        self._metrics.reset()
        for part in self._buffer:  # the rise, from rest to the crossing
            self._feed(part[part[:, F.T] <= self._start + self.window])
        self._buffer = []
        return i + first_above


class ShutdownDetector:
    """Feed frames in time order; ``update`` returns the shut-downs that reached rest."""

    def __init__(self, b: float, rest_speed: float = 50 * RPM, idle_speed: float = 600 * RPM) -> None:
        if not 0 <= rest_speed < idle_speed:
            raise ValueError("need 0 <= rest_speed < idle_speed")
        self.rest_speed, self.idle_speed = rest_speed, idle_speed
        self._metrics = RunningMetrics(b)
        self._start: float | None = None  # the last frame above idle, while no rest since
        #: that frame and its record (None: in the frame already), fed lazily
        self._first: tuple[np.ndarray, np.ndarray | None] | None = None
        self._fed = False

    def reset(self) -> None:
        """Forget a fall in progress."""
        self._start, self._first, self._fed = None, None, False

    def update(self, frames: np.ndarray, sub: np.ndarray | None = None) -> list[ShutdownEvent]:
        """Look at the next frames; the shut-downs that reached rest in them."""
        n = frames.shape[0]
        if n and (frames[0, F.OMEGA0] if n == 1 else frames[:, F.OMEGA0].min()) >= self.idle_speed:
            # the live node's usual call while running: the latest frame above idle, kept
            # as it is (a view) until a fall needs it
            self._start, self._fed = float(frames[-1, F.T]), False
            self._first = (frames[-1:], None if sub is None else sub[-1:])
            return []
        if sub is not None:
            frames = np.hstack([frames, sub])
        done: list[ShutdownEvent] = []
        w = frames[:, F.OMEGA0]
        i = 0
        while i < n:
            above = np.flatnonzero(w[i:] >= self.idle_speed)
            rest = np.flatnonzero(w[i:] < self.rest_speed)
            r = i + int(rest[0]) if rest.size else n
            before = above[above + i < r]
            if before.size:  # a later frame above idle: the fall starts there (lazily)
                j = i + int(before[-1])
                self._start, self._first, self._fed = float(frames[j, F.T]), (frames[j:j + 1], None), False
                i = j + 1
            if self._start is None:
                i = r + 1 if r < n else n
                continue
            if i < r or r < n:
                if not self._fed:
                    self._metrics.reset()
                    assert self._first is not None
                    row, rec = self._first
                    self._feed(row if rec is None else np.hstack([row, rec]))
                    self._fed = True
                self._feed(frames[i:min(r + 1, n)])
            if r < n:
                done.append(ShutdownEvent(self._start, float(frames[r, F.T]), self._metrics.value()))
                self.reset()
                i = r + 1
            else:
                i = n
        return done

    def _feed(self, rows: np.ndarray) -> None:
        if rows.shape[0] == 0:
            return
        if rows.shape[1] > F.NCOL:
            self._metrics.update(rows[:, :F.NCOL], rows[:, F.NCOL:])
        else:
            self._metrics.update(rows)
