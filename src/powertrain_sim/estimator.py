"""The estimator pipeline: input gate -> stepper -> frames -> windowed and since-start metrics.

One object serves every driver: the live ROS node, bag-in/bag-out estimation, ``simulate``
and the tests feed it flywheel samples and take its blocks; none of them repeats its logic.
It knows nothing of ROS, files or wall-clock time.

Time. Stamps arrive as int64 nanoseconds (``push_ns``: the node, bags) or as model seconds
(``push``: synthetic traces, studies). For stamps, the model's time origin is the whole
second at or before the first stamp, subtracted here as integers, once; the model runs in
float seconds from there, and every output stamp is that origin plus the frame time
rounded to the nanosecond, which gives back each input stamp exactly for 2**51 ns (26
days) after the origin.

The input gate (``gate.py``) rejects and counts bad samples and decides on gaps and time
that jumps; a segment that restarts re-initialises the model at its first sample (drag
equilibrium at its speed). Metrics keep accumulating across it (a segment whose time goes
back starts a new sliding window).

Metrics. ``Block.theta01_dot_pp``, ``rattle_23``, ``rattle_34`` are the sliding-window
values over the last ``metrics_window_s`` (``signals.window``), after every row: what the
node publishes and ``estimate`` records. ``since_start_metrics`` (``window_metrics``, its
older name) are the cumulative ones since the start or the last ``reset_metrics``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from . import _jit
from .gate import GateConfig, InputCounts, InputGate
from .integrate import DEFAULT_H_MAX, Divergence, Stepper
from .integrate.stepper import as_samples, frame_record, joined_records
from .models import frame as F
from .one_sample import step_one
from .params import DrivelineParams
from .signals.metrics import RunningMetrics, TransientMetrics
from .signals.residuals import KEEP_S, NO_RESIDUALS, Residuals, ResidualTracker
from .signals.window import WindowedMetrics

__all__ = ["Block", "Estimator", "GateConfig", "InputCounts", "Residuals", "model_origin_ns"]

NS = 1_000_000_000


def row_stamp(t: float, origin_ns: int = 0) -> np.ndarray:
    """One row's stamp (int64 ns) from its model time (s), plus ``origin_ns``: Python's
    round() is half-even, as ``np.rint`` for a block, without numpy's per-call cost."""
    return np.array([round(float(t) * 1e9) + origin_ns], dtype=np.int64)


def model_origin_ns(first_stamp_ns: int) -> int:
    """The model's time origin for a stream whose first stamp is this: its whole second."""
    return (int(first_stamp_ns) // NS) * NS


@dataclass
class Block:
    """Output of one ``push``: frames and the windowed metrics after each frame.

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
    sub: np.ndarray | None = None  # the rows' metric records (models/frame.py SUB_COLUMNS)
    stamps_ns: np.ndarray = field(default_factory=lambda: np.empty(0, np.int64))  # per frame
    #: residuals of measured hub speeds that this block's frames covered (``push_hub_ns``)
    residuals: Residuals = NO_RESIDUALS
    #: every windowed value after each row, (m, 9): ``WindowedMetrics.update``'s columns
    window: np.ndarray = field(default_factory=lambda: np.empty((0, 9)))
    std: np.ndarray | None = None  # the observer's: standard deviation of each frame column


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
        residual_window_s: float = 0.2,
        metrics_window_s: float = 1.5,
        residual_keep_s: float = KEEP_S,
    ) -> None:
        self.params = params
        self.gate = InputGate(gate)
        self.stepper = Stepper(params, model=model, h_max=h_max, n_out=n_out, average=average)
        self.window = WindowedMetrics(params.b, metrics_window_s)  # validates the length
        self.metrics = RunningMetrics(params.b)  # since the start (or the last reset)
        self.origin_ns: int | None = None  # set by the first push_ns
        #: measured hub speed minus the estimate's omega1 (signals/residuals.py)
        #: (``residual_keep_s``: how far back estimates wait for a late measured sample; 0
        #: where none will come, e.g. offline on a bag without one)
        self.residuals = ResidualTracker(residual_window_s, residual_keep_s)
        self._run = np.empty((1, 3))  # the since-start values of one row: not kept

    @property
    def counts(self) -> InputCounts:
        return self.gate.counts

    def push_ns(self, stamps_ns: np.ndarray, omega0: np.ndarray | float) -> Block:
        """Take samples stamped in int64 nanoseconds (arrival order) and flywheel speeds
        (rad/s); the block's ``stamps_ns`` are in the same time base."""
        ns = np.asarray(stamps_ns, dtype=np.int64).reshape(-1)
        if self.origin_ns is None:
            if ns.size == 0:
                return self.push(np.empty(0), np.empty(0))
            self.origin_ns = model_origin_ns(ns[0])
        if ns.size == 1:
            ws = np.broadcast_to(np.asarray(omega0, dtype=np.float64), ns.shape)
            return self.push_one_ns(int(ns[0]), float(ws[0]))
        block = self.push((ns - self.origin_ns) * 1e-9, omega0)
        block.stamps_ns += self.origin_ns
        # the instantaneous hub speed at the frame instants (not the published means)
        block.residuals = self.residuals.add_estimates(block.stamps_ns, block.frames[:, F.OMEGA1])
        return block

    def push_one_ns(self, stamp_ns: int, omega0: float) -> Block:
        """``push_ns`` of one sample given as Python numbers (the live node's call): where
        ``push`` would make exactly ``one_sample.step_one``'s calls, that one compiled call
        and little Python around it; the same bits either way."""
        if self.origin_ns is None:
            return self.push_ns(np.array([stamp_ns], dtype=np.int64), np.array([omega0]))
        origin, st = self.origin_ns, self.stepper
        t = (stamp_ns - origin) * 1e-9  # push_ns's int64 arithmetic: exact, one rounding
        if st.started and st.n_out == 1 and _jit.realized() and self.gate.passes_one(t, omega0):
            block = self._step_one(np.array([t]), np.array([omega0]), origin)
        else:
            block = self.push(np.array([t]), np.array([omega0]))
            block.stamps_ns += origin
        if block.frames.shape[0]:
            # the instantaneous hub speed at the frame instant (not the published mean)
            block.residuals = self.residuals.add_estimate(int(block.stamps_ns[0]),
                                                          float(block.frames[0, F.OMEGA1]))
        return block

    def _step_one(self, ts: np.ndarray, ws: np.ndarray, origin: int) -> Block:
        """``push`` of one sample that the gate passed, in one compiled call, stamped in the
        time base of ``origin`` (ns)."""
        st = self.stepper
        out, mean, sub = st.buffers(1)
        win = np.empty((1, 9))
        k_bad, theta0, i = step_one(*st.advance_args(ts, ws, out, mean, sub),
                                    *self.metrics.accumulate_args(), self._run,
                                    *self.window.slide_args(), win)
        if k_bad >= 0:  # no frame: the model restarts at the sample, as push would
            why = st.diverged(ts, ws, k_bad, theta0)
            self.counts.resets += 1
            return self.block_of(F.joined([]), F.joined([]), joined_records([]), [why])
        st.advanced(ts, ws, theta0)
        self.window.finish(ts, sub, win, i)
        return Block(out, mean if st.average else out, win[:, 0], win[:, 1], win[:, 2], [],
                     sub, row_stamp(ts[0], origin), window=win)

    def push_hub_ns(self, stamps_ns: np.ndarray, omega1: np.ndarray | float) -> Residuals:
        """Measured clutch-hub speeds (rad/s) stamped in int64 ns, as the stamps of
        ``push_ns``: the residuals of those the estimate already covers (the others follow
        in the ``residuals`` of a later block)."""
        ns = np.asarray(stamps_ns, dtype=np.int64).reshape(-1)
        w = np.broadcast_to(np.asarray(omega1, dtype=np.float64), ns.shape)
        return self.residuals.add_measured(ns, w)

    def push(self, t: np.ndarray | float, omega0: np.ndarray | float) -> Block:
        """Take samples: model times t (s) and flywheel speeds omega0 (rad/s), in arrival
        order; the block's ``stamps_ns`` are the frame times in nanoseconds."""
        ts, ws = as_samples(t, omega0)
        pieces: list[np.ndarray] = []
        means: list[np.ndarray] = []
        subs: list[np.ndarray] = []
        resets: list[Divergence] = []
        for seg in self.gate.split(ts, ws):
            seg_t, seg_w = seg.t, seg.w
            if seg.restart is not None and self.stepper.started:
                self.stepper.reset(seg_t[0], seg_w[0])
                pieces.append(self.stepper.frame_now())
                means.append(pieces[-1])
                subs.append(frame_record(pieces[-1], self.params.b))
                seg_t, seg_w = seg_t[1:], seg_w[1:]
            result = self.stepper.step(seg_t, seg_w)
            pieces.append(result.frames)
            means.append(result.frames if result.mean is None else result.mean)
            assert result.sub is not None  # the kernel writes a record per row
            subs.append(result.sub)
            resets += result.resets
        self.counts.resets += len(resets)
        frames = F.joined(pieces)
        published = F.joined(means) if means else frames
        return self.block_of(frames, published, joined_records(subs), resets)

    def block_of(self, frames: np.ndarray, published: np.ndarray, sub: np.ndarray,
                 resets: list[Divergence], std: np.ndarray | None = None) -> Block:
        """The block of these rows: both metrics take them, stamps from their model times."""
        self.metrics.update(frames, sub)
        win = self.window.update(frames, sub)
        stamps = (row_stamp(frames[0, F.T]) if frames.shape[0] == 1
                  else np.rint(frames[:, F.T] * 1e9).astype(np.int64))
        return Block(frames, published, win[:, 0], win[:, 1], win[:, 2], resets, sub, stamps,
                     window=win, std=std)

    def finish(self) -> None:
        """The input has ended: samples held by the gate as a possible jump are rejected."""
        self.gate.finish()
        self.residuals.finish()

    def since_start_metrics(self) -> TransientMetrics:
        """Metrics over everything pushed since the start or the last ``reset_metrics``."""
        return self.metrics.value()

    window_metrics = since_start_metrics  # the older name

    def windowed_metrics(self) -> TransientMetrics:
        """Metrics over the sliding window after the last row."""
        return self.window.value()

    def reset_metrics(self) -> None:
        """Clear the since-start accumulator and the sliding window."""
        self.metrics.reset()
        self.window.reset()
