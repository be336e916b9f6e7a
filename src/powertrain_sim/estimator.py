"""The estimator pipeline: input gate -> stepper -> frames -> streaming metrics.

One object serves every driver: the live ROS node, bag-in/bag-out estimation, ``simulate``
and the tests feed it flywheel samples and take its blocks; none of them repeats its logic.
It knows nothing of ROS, files or wall-clock time.

Input gate (each rejected sample is counted, never reaches the model, and is dropped):
  nonfinite   NaN or inf stamp or speed
  negative    speed below 0 rad/s
  absurd      speed above ``max_speed`` (rad/s)
  backwards   stamp earlier than the last accepted one
  repeated    stamp equal to the last accepted one
A gap longer than ``max_gap`` (s) between accepted samples cannot be bridged by the
linear hold: the model is re-initialised at the new sample (drag equilibrium at its speed)
and the gap is counted. Metrics keep accumulating across it.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from itertools import pairwise

import numpy as np

from .integrate import DEFAULT_H_MAX, Divergence, Stepper
from .integrate.stepper import as_samples, frame_record, joined_records
from .models import frame as F
from .params import DrivelineParams
from .signals.inputs import RPM
from .signals.metrics import RunningMetrics, TransientMetrics


@dataclass(frozen=True)
class GateConfig:
    """Input gate thresholds: ``max_speed`` (rad/s), ``max_gap`` (s)."""

    max_speed: float = 10000.0 * RPM
    max_gap: float = 0.05

    def __post_init__(self) -> None:
        if not (self.max_speed > 0 and self.max_gap > 0):
            raise ValueError("max_speed and max_gap must be > 0")


@dataclass
class InputCounts:
    """How many input samples went where."""

    accepted: int = 0
    nonfinite: int = 0
    negative: int = 0
    absurd: int = 0
    backwards: int = 0
    repeated: int = 0
    gaps: int = 0
    resets: int = 0  # model re-initialised after a diverged state

    @property
    def rejected(self) -> int:
        return self.nonfinite + self.negative + self.absurd + self.backwards + self.repeated

    def as_dict(self) -> dict[str, int]:
        return {**asdict(self), "rejected": self.rejected}


@dataclass
class Block:
    """Output of one ``push``: frames and the running metrics after each frame.

    ``frames`` are instantaneous states at the output instants; ``published`` are the
    frames to publish: with ``average`` the mean over the substeps since the previous
    output instant (anti-aliased), else the instantaneous ones; ``sub`` the metric record
    of each row, taken at every integrator substep (the metrics use these).
    """

    frames: np.ndarray
    published: np.ndarray
    theta01_dot_pp: np.ndarray
    rattle_23: np.ndarray
    rattle_34: np.ndarray
    resets: list[Divergence] = field(default_factory=list)
    sub: np.ndarray | None = None


class Estimator:
    """Drive the model with flywheel samples and keep the running metrics."""

    def __init__(
        self,
        params: DrivelineParams,
        model: str = "4dof",
        h_max: float = DEFAULT_H_MAX,
        n_out: int = 1,
        gate: GateConfig | None = None,
        average: bool = False,
    ) -> None:
        self.params = params
        self.gate = gate or GateConfig()
        self.stepper = Stepper(params, model=model, h_max=h_max, n_out=n_out, average=average)
        self.metrics = RunningMetrics(params.b)
        self.counts = InputCounts()

    def push(self, t: np.ndarray | float, omega0: np.ndarray | float) -> Block:
        """Take samples: stamps t (s) and flywheel speeds omega0 (rad/s), in arrival order."""
        ts, ws = as_samples(t, omega0)
        pieces: list[np.ndarray] = []
        means: list[np.ndarray] = []
        subs: list[np.ndarray] = []
        resets: list[Divergence] = []
        for seg_t, seg_w in self._segments(ts, ws):
            if self.stepper.started and seg_t[0] - self.stepper.t > self.gate.max_gap:
                self.counts.gaps += 1
                self.stepper.reset(seg_t[0], seg_w[0])
                pieces.append(self.stepper.frame_now())
                means.append(pieces[-1])
                subs.append(frame_record(pieces[-1], self.params.b))
                seg_t, seg_w = seg_t[1:], seg_w[1:]
            result = self.stepper.step(seg_t, seg_w)
            pieces.append(result.frames)
            means.append(result.frames if result.mean is None else result.mean)
            subs.append(result.sub)
            resets += result.resets
        self.counts.resets += len(resets)
        frames = F.joined(pieces)
        published = F.joined(means) if means else frames
        sub = joined_records(subs)
        run = self.metrics.update(frames, sub)
        return Block(frames, published, run["theta01_dot_pp"], run["rattle_23"],
                     run["rattle_34"], resets, sub)

    def _segments(self, ts: np.ndarray, ws: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
        """Accepted samples, split before each gap; rejects counted."""
        last = self.stepper.t if self.stepper.started else -np.inf
        ok = self._fast_path(ts, ws, last)
        if not ok:
            keep = np.zeros(ts.size, dtype=bool)
            for i in range(ts.size):
                reason = self._reject_reason(ts[i], ws[i], last)
                if reason is None:
                    keep[i] = True
                    last = ts[i]
                else:
                    setattr(self.counts, reason, getattr(self.counts, reason) + 1)
            ts, ws = ts[keep], ws[keep]
        self.counts.accepted += ts.size
        if ts.size <= 1:  # (the live node's usual call) a gap before it is handled by push
            return [(ts, ws)] if ts.size else []
        prev = np.concatenate([[self.stepper.t if self.stepper.started else ts[0]], ts[:-1]])
        cuts = np.flatnonzero(ts - prev > self.gate.max_gap)
        bounds = [0, *cuts.tolist(), ts.size]
        return [(ts[a:b], ws[a:b]) for a, b in pairwise(bounds) if b > a]

    def _fast_path(self, ts: np.ndarray, ws: np.ndarray, last: float) -> bool:
        if ts.size == 0:
            return True
        if ts.size == 1:  # plain floats: numpy's reductions cost more than the test
            t, w = float(ts[0]), float(ws[0])
            return math.isfinite(t) and math.isfinite(w) and 0.0 <= w <= self.gate.max_speed and t > last
        return bool(
            np.all(np.isfinite(ts)) and np.all(np.isfinite(ws))
            and np.all(ws >= 0.0) and np.all(ws <= self.gate.max_speed)
            and ts[0] > last and np.all(np.diff(ts) > 0)
        )

    def _reject_reason(self, t: float, w: float, last: float) -> str | None:
        if not (np.isfinite(t) and np.isfinite(w)):
            return "nonfinite"
        if w < 0.0:
            return "negative"
        if w > self.gate.max_speed:
            return "absurd"
        if t < last:
            return "backwards"
        if t == last:
            return "repeated"
        return None

    def window_metrics(self) -> TransientMetrics:
        """Metrics over everything pushed since the last ``reset_metrics``."""
        return self.metrics.value()

    def reset_metrics(self) -> None:
        self.metrics.reset()
