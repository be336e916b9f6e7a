"""Real-time stepper: keeps a model's state between calls and advances it sample by sample.

Feed it timestamped flywheel speeds, one at a time (live) or in blocks (batch): the result
is the same to the last bit, because a block is only a loop over single samples in the
compiled kernel, and the state carried between calls is fixed-size (the 8 (or 2) state
values, the 4 mode integers of the nonsmooth elements, the last flywheel acceleration). A
diverged state (non-finite or beyond physical bounds) is detected after each sample,
reported, and the model is reset to equilibrium at the current input speed; frames of the
diverged sample are never returned.

Cost per input sample is bounded: n substeps (n = ceil(dt / h_max), 25 at 1 kHz) of one
RK4 step each, plus, per located mode switch, a re-step to the crossing and one more
right-hand side; at most ``max_events`` switches per substep, so at worst
n (1 + 2 max_events) RK4 steps and n max_events extra right-hand sides (docs/performance.md
gives the measured times).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..models import frame as F
from ..models import get_model
from ..models.records import frame_records
from ..params import DrivelineParams
from .kernel import METHOD_CODES, MODEL_CODES, NMODES, STAMP_SLACK, advance, prefill

DEFAULT_H_MAX = 4e-5  # s; 10 substeps per period of the 2.5 kHz mesh mode (docs/performance.md)
DEFAULT_MAX_EVENTS = 4  # mode switches located per substep at most (bounds the cost)
DEFAULT_METHOD = "exp"  # exact flow per mode (kernel.py); "rk4" for the curve


def as_samples(t: np.ndarray | float, omega0: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
    """Stamps and speeds as two float64 arrays of one length (scalars become one sample)."""
    ts, ws = float_array(t), float_array(omega0)
    if ts.shape != ws.shape or ts.ndim != 1:
        raise ValueError("t and omega0 must be 1-D and of equal length")
    return ts, ws


def float_array(v: np.ndarray | float) -> np.ndarray:
    """A writable C-contiguous float64 array: numba compiles a version of the kernel for
    each layout and each read-only flag of its arrays (~7 s each, none of which the
    warm-up had made for a read-only trace or a decoded buffer); so the kernel sees one."""
    if (type(v) is np.ndarray and v.dtype == np.float64 and v.flags.c_contiguous
            and v.flags.writeable):  # the usual case, at no cost
        return v if v.ndim else v.reshape(1)
    return np.atleast_1d(np.array(v, dtype=np.float64, order="C"))


def frame_record(frames: np.ndarray, b: float) -> np.ndarray:
    """Metric records of frames taken one per substep end (``models.records``)."""
    sub = np.empty((frames.shape[0], F.NSUB))
    frame_records(np.ascontiguousarray(frames), float(b), sub)
    return sub


def joined_records(parts: list[np.ndarray]) -> np.ndarray:
    if len(parts) == 1:
        return parts[0]
    return np.concatenate(parts) if parts else np.empty((0, F.NSUB))


_A = np.ndarray
#: ``advance``'s arguments (``Stepper.advance_args``)
AdvanceArgs = tuple[int, int, _A, _A, _A, _A, float, float, float, _A, _A, float, int, int, _A, _A,
                    _A, _A, tuple[_A, ...]]


@dataclass(frozen=True)
class Divergence:
    """A reset of the model: at sample time ``t`` (s) the state left its bounds."""

    t: float
    reason: str


@dataclass
class StepResult:
    """Frames (rows per ``models.frame.COLUMNS``) and any resets during one call.

    ``frames`` are instantaneous; ``mean`` (with ``average=True``) holds the same rows
    averaged over the substeps since the previous output instant (anti-aliased); ``sub``
    the metric record of each row's output interval, taken at every substep end.
    """

    frames: np.ndarray
    resets: list[Divergence] = field(default_factory=list)
    mean: np.ndarray | None = None
    sub: np.ndarray | None = None  # metric records per frame row (models.frame.SUB_COLUMNS)


class Stepper:
    """Fixed-substep, event-located integration of the 4DOF (or 2DOF) model driven by
    flywheel speed.

    ``h_max`` is the largest internal substep (s), lowered to the model's stability bound
    (``stable_step``) where that is smaller; ``n_out`` frames are produced per input
    interval (1: one per sample, at its stamp); ``max_events`` bounds the mode switches
    located per substep (``events_located`` and ``events_saturated`` count them).
    """

    def __init__(
        self,
        params: DrivelineParams,
        model: str = "4dof",
        h_max: float = DEFAULT_H_MAX,
        n_out: int = 1,
        average: bool = False,
        max_events: int = DEFAULT_MAX_EVENTS,
        method: str = DEFAULT_METHOD,
    ) -> None:
        if not h_max > 0:
            raise ValueError(f"h_max must be > 0 s, got {h_max!r}")
        if int(n_out) != n_out or n_out < 1:
            raise ValueError(f"n_out must be a whole number >= 1, got {n_out!r}")
        self.params = params
        self.model_name = model
        self._model = get_model(model)
        self._p = params.as_array()
        self._limits = self._model.state_limits(params)
        self.h_max = min(float(h_max), self._model.stable_step(params))
        self.n_out = int(n_out)
        self.average = bool(average)
        if int(max_events) != max_events or max_events < 1:
            raise ValueError(f"max_events must be a whole number >= 1, got {max_events!r}")
        self.max_events = int(max_events)
        if method not in METHOD_CODES:
            raise ValueError(f"method must be one of {sorted(METHOD_CODES)}, got {method!r}")
        self.method = method
        nz = self._model.NSTATE + 3
        self._cache = (np.zeros((NMODES, nz, nz)), np.zeros((NMODES, nz, nz)),
                       np.zeros(NMODES, dtype=np.int64), np.zeros(NMODES), np.zeros(1))
        if method != "rk4":  # every mode's exponential for the substep of a 1 kHz input
            h_1k = 1e-3 / max(1, math.ceil(1e-3 / self.h_max * (1.0 - STAMP_SLACK)))
            prefill(MODEL_CODES[model], self._p, h_1k, self._cache)
        self.x = np.zeros(self._model.NSTATE)
        self.mode = np.zeros(self._model.NMODE, dtype=np.int64)
        self.a0 = 0.0  # flywheel acceleration of the last interval (rad/s^2)
        self._counts = np.zeros(2, dtype=np.int64)
        self.t: float | None = None  # time of the last sample taken (s)
        self.omega0 = 0.0
        self.theta0 = 0.0
        self.reset_count = 0

    @property
    def started(self) -> bool:
        return self.t is not None

    @property
    def events_located(self) -> int:
        """Mode switches located so far (stage, stick-slip, backlash)."""
        return int(self._counts[0])

    @property
    def events_saturated(self) -> int:
        """Substeps that reached ``max_events`` and were completed without locating more."""
        return int(self._counts[1])

    def set_state(self, x: np.ndarray) -> None:
        """Put the model into state x (at the last sample time); its mode follows from x."""
        self.x = np.array(x, dtype=np.float64)
        self.mode = self._model.mode_of(self.x, self.omega0, self.a0, self._p)

    def reset(self, t: float, omega0: float, theta0: float | None = None) -> None:
        """Restart at time t (s) in drag equilibrium at flywheel speed omega0 (rad/s)."""
        self.x = self._model.equilibrium(self.params, float(omega0))
        self.t = float(t)
        self.omega0 = float(omega0)
        self.a0 = 0.0
        self.mode = self._model.mode_of(self.x, self.omega0, 0.0, self._p)
        if theta0 is not None:
            self.theta0 = float(theta0)

    def step(self, t: np.ndarray | float, omega0: np.ndarray | float) -> StepResult:
        """Advance through samples with strictly increasing stamps t (s), speeds omega0 (rad/s).

        The first sample ever taken only sets the initial equilibrium and yields its frame.
        """
        ts, ws = as_samples(t, omega0)
        chunks: list[np.ndarray] = []
        means: list[np.ndarray] = []
        subs: list[np.ndarray] = []
        resets: list[Divergence] = []
        if ts.size and self.t is None:
            self.reset(ts[0], ws[0])
            chunks.append(self.frame_now())
            means.append(chunks[-1])
            subs.append(frame_record(chunks[-1], self.params.b))
            ts, ws = ts[1:], ws[1:]
        while ts.size:
            assert self.t is not None  # started above
            if ts[0] <= self.t or (ts.size > 1 and np.any(np.diff(ts) <= 0)):
                raise ValueError("sample stamps must increase strictly")
            out, mean, sub = self.buffers(ts.size)
            k_bad, theta0 = advance(*self.advance_args(ts, ws, out, mean, sub))
            done = ts.size if k_bad < 0 else k_bad
            chunks.append(out[: done * self.n_out])
            means.append(mean[: done * self.n_out])
            subs.append(sub[: done * self.n_out])
            if k_bad < 0:
                self.advanced(ts, ws, theta0)
                break
            resets.append(self.diverged(ts, ws, k_bad, theta0))
            ts, ws = ts[k_bad + 1:], ws[k_bad + 1:]
        mean_frames = F.joined(means) if self.average else None
        return StepResult(F.joined(chunks), resets, mean_frames, joined_records(subs))

    def buffers(self, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Frames, their means (none without ``average``) and records for n samples."""
        out = np.empty((n * self.n_out, F.NCOL))
        return out, np.empty((out.shape[0] if self.average else 0, F.NCOL)), np.empty(
            (out.shape[0], F.NSUB))

    def advance_args(self, ts: np.ndarray, ws: np.ndarray, out: np.ndarray, mean: np.ndarray,
                     sub: np.ndarray) -> AdvanceArgs:
        """``advance``'s arguments for samples ts, ws (started, stamps after ``t``) into
        ``buffers``; a compiled caller passes them on in this order."""
        assert self.t is not None  # started
        return (MODEL_CODES[self.model_name], METHOD_CODES[self.method], self.x, self.mode,
                self._p, self._limits, self.t, self.omega0, self.theta0, ts, ws, self.h_max,
                self.n_out, self.max_events, out, mean, sub, self._counts, self._cache)

    def advanced(self, ts: np.ndarray, ws: np.ndarray, theta0: float) -> None:
        """``advance`` went through every sample: the stepper is at the last one."""
        self.theta0 = theta0
        t_prev = self.t if ts.size == 1 else float(ts[-2])
        w_prev = self.omega0 if ts.size == 1 else float(ws[-2])
        assert t_prev is not None  # started
        self.a0 = (float(ws[-1]) - w_prev) / (float(ts[-1]) - t_prev)
        self.t, self.omega0 = float(ts[-1]), float(ws[-1])

    def diverged(self, ts: np.ndarray, ws: np.ndarray, k_bad: int, theta0: float) -> Divergence:
        """``advance`` left the state's bounds at sample k_bad: the model restarts there."""
        self.theta0 = theta0
        why = Divergence(float(ts[k_bad]), self._describe(self.x))
        self.reset_count += 1
        self.reset(ts[k_bad], ws[k_bad])
        return why

    def frame_now(self) -> np.ndarray:
        """The frame (1 row) of the current state at the last sample time."""
        row = np.zeros((1, F.NCOL))
        row[0, F.T], row[0, F.THETA0], row[0, F.OMEGA0] = self.t, self.theta0, self.omega0
        self._model.write_frame(self.x, self.omega0, self.a0, self.mode, self._p, row[0])
        return row

    def _describe(self, x: np.ndarray) -> str:
        if not np.all(np.isfinite(x)):
            return "state not finite"
        i = int(np.argmax(np.abs(x) / self._limits))
        return f"state component {i} = {x[i]:.3g} beyond its bound {self._limits[i]:.3g}"

