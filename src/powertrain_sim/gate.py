"""The estimator's input gate: which flywheel samples reach the model, and on which timeline.

Each rejected sample is counted, never reaches the model, and is dropped:
  nonfinite   NaN or inf stamp or speed
  negative    speed below 0 rad/s
  absurd      speed above ``max_speed`` (rad/s)
  repeated    stamp equal to the last accepted one
  backwards   stamp behind the last accepted one, not followed by a stream behind it
  future      stamp more than ``max_gap`` ahead, not followed by a stream from there

Time that jumps. A sample that does not continue the current timeline (behind the last
accepted stamp, or more than ``max_gap`` ahead of it) is held as the start of a candidate
timeline. Samples that continue the current timeline discard the candidate (a lone outlier:
one far-future stamp never becomes the "latest" one and never blocks what follows). When
``confirm`` consecutive samples continue the candidate instead (each after the previous by
at most ``max_gap``), the stream has moved: the model is re-initialised at the candidate's
first sample, like after a gap, and the held samples are stepped. Forward, that is a gap
(``gaps``, as a stream that pauses and resumes); backward a ``time_resets`` (a looped
replay, a restarted publisher, a /clock that jumps back). The price: after a jump the first
``confirm - 1`` samples come out one call later, together.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from .signals.inputs import RPM


@dataclass(frozen=True)
class GateConfig:
    """Input gate thresholds: ``max_speed`` (rad/s), ``max_gap`` (s), ``confirm`` (samples
    that make a jumped stream the new timeline)."""

    max_speed: float = 10000.0 * RPM
    max_gap: float = 0.05
    confirm: int = 3

    def __post_init__(self) -> None:
        if not (self.max_speed > 0 and self.max_gap > 0):
            raise ValueError("max_speed and max_gap must be > 0")
        if int(self.confirm) != self.confirm or self.confirm < 1:
            raise ValueError(f"confirm must be a whole number >= 1, got {self.confirm!r}")


@dataclass
class InputCounts:
    """How many input samples went where."""

    accepted: int = 0
    nonfinite: int = 0
    negative: int = 0
    absurd: int = 0
    backwards: int = 0
    repeated: int = 0
    future: int = 0
    gaps: int = 0  # the model re-initialised: a gap, or a confirmed jump forward
    time_resets: int = 0  # the model re-initialised: a confirmed jump back in time
    resets: int = 0  # model re-initialised after a diverged state

    @property
    def rejected(self) -> int:
        """Samples that never reached the model."""
        return self.nonfinite + self.negative + self.absurd + self.backwards + self.repeated + self.future

    def as_dict(self) -> dict[str, int]:
        """Every count by name, with ``rejected``."""
        return {**asdict(self), "rejected": self.rejected}


@dataclass(frozen=True)
class Segment:
    """Accepted samples on one timeline; ``restart`` says whether the model re-initialises
    at the first one (None: it continues from the last sample before), and why."""

    t: np.ndarray
    w: np.ndarray
    restart: str | None  # None, "gap" or "time_reset"


class InputGate:
    """Sorts samples into segments of one timeline each; counts the rest (module doc)."""

    def __init__(self, config: GateConfig | None = None) -> None:
        self.config = config or GateConfig()
        self.counts = InputCounts()
        self.last: float | None = None  # stamp of the last accepted sample (s)
        self._held: list[tuple[float, float]] = []  # the candidate timeline

    @property
    def held(self) -> int:
        """Samples held as a candidate timeline, not yet accepted or rejected."""
        return len(self._held)

    def split(self, ts: np.ndarray, ws: np.ndarray) -> list[Segment]:
        """The accepted samples of ``ts``, ``ws`` (float64, arrival order) as segments."""
        if self.passes(ts, ws):  # the usual call: one segment, nothing to count
            return [Segment(ts, ws, None)] if ts.size else []
        out: list[tuple[list[float], list[float], str | None]] = []
        for t, w in zip(ts.tolist(), ws.tolist(), strict=True):
            self._one(t, w, out)
        return [Segment(np.array(a), np.array(b), r) for a, b, r in out if a]

    def finish(self) -> None:
        """The input has ended: a candidate still held was an outlier after all."""
        self._discard()

    def passes(self, ts: np.ndarray, ws: np.ndarray) -> bool:
        """Whether every sample goes on the current timeline as it came (then all are
        accepted, as ``split`` would: one segment, no restart); else nothing is taken."""
        if not self._clean(ts, ws):
            return False
        self.counts.accepted += ts.size
        self.last = float(ts[-1]) if ts.size else self.last
        return True

    def passes_one(self, t: float, w: float) -> bool:
        """``passes`` of one sample given as floats (the live node's)."""
        if not self._clean_one(t, w):
            return False
        self.counts.accepted += 1
        self.last = t
        return True

    def _clean_one(self, t: float, w: float) -> bool:
        # plain floats: numpy's reductions cost more than the test
        last = self.last
        if self._held or last is None:
            return False
        c = self.config
        return (math.isfinite(t) and math.isfinite(w) and 0.0 <= w <= c.max_speed
                and last < t <= last + c.max_gap)

    def _clean(self, ts: np.ndarray, ws: np.ndarray) -> bool:
        if ts.size == 1:
            return self._clean_one(float(ts[0]), float(ws[0]))
        if self._held or self.last is None:
            return ts.size == 0
        c, last = self.config, self.last
        if ts.size == 0:
            return True
        d = np.diff(ts)
        return bool(np.all(np.isfinite(ts)) and np.all(np.isfinite(ws)) and np.all(ws >= 0.0)
                    and np.all(ws <= c.max_speed) and last < ts[0] <= last + c.max_gap
                    and np.all(d > 0) and np.all(d <= c.max_gap))

    def _one(self, t: float, w: float, out: list) -> None:
        c, n = self.config, self.counts
        if not (math.isfinite(t) and math.isfinite(w)):
            n.nonfinite += 1
            return
        if w < 0.0:
            n.negative += 1
            return
        if w > c.max_speed:
            n.absurd += 1
            return
        last = self.last
        if last is None:  # the first sample starts the first timeline
            self._accept(t, w, out, "start")
            return
        if last < t <= last + c.max_gap:  # the current timeline goes on
            self._discard()
            self._accept(t, w, out, None)
            return
        if t == last:
            n.repeated += 1
            return
        if self._held:
            h = self._held[-1][0]
            if t == h:
                n.repeated += 1
                return
            if not h < t <= h + c.max_gap:  # fits neither timeline: a new candidate
                self._discard()
        self._held.append((t, w))
        if len(self._held) >= c.confirm:
            held, self._held = self._held, []
            kind = "time_reset" if held[0][0] < last else "gap"
            if kind == "gap":
                n.gaps += 1
            else:
                n.time_resets += 1
            for i, (tt, ww) in enumerate(held):
                self._accept(tt, ww, out, kind if i == 0 else None)

    def _accept(self, t: float, w: float, out: list, restart: str | None) -> None:
        if restart is not None or not out:
            out.append(([], [], None if restart == "start" else restart))
        out[-1][0].append(t)
        out[-1][1].append(w)
        self.counts.accepted += 1
        self.last = t

    def _discard(self) -> None:
        if not self._held:
            return
        if self._held[0][0] < (self.last or -math.inf):
            self.counts.backwards += len(self._held)
        else:
            self.counts.future += len(self._held)
        self._held = []
