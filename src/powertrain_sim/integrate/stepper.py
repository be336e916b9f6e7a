"""Real-time stepper: keeps a model's state between calls and advances it sample by sample.

Feed it timestamped flywheel speeds, one at a time (live) or in blocks (batch): the result
is the same to the last bit, because a block is only a loop over single samples in the
compiled kernel. A diverged state (non-finite or beyond physical bounds) is detected after
each sample, reported, and the model is reset to equilibrium at the current input speed;
frames of the diverged sample are never returned.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..models import frame as F
from ..models import get_model
from ..params import DrivelineParams
from .kernel import MODEL_CODES, advance

DEFAULT_H_MAX = 4e-5  # s; 10 substeps per period of the 2.5 kHz mesh mode (see README)


def as_samples(t: np.ndarray | float, omega0: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
    """Stamps and speeds as two float64 arrays of one length (scalars become one sample)."""
    ts, ws = _float_array(t), _float_array(omega0)
    if ts.shape != ws.shape or ts.ndim != 1:
        raise ValueError("t and omega0 must be 1-D and of equal length")
    return ts, ws


def _float_array(v: np.ndarray | float) -> np.ndarray:
    if type(v) is np.ndarray and v.dtype == np.float64:  # the usual case, at no cost
        return v if v.ndim else v.reshape(1)
    return np.atleast_1d(np.asarray(v, dtype=np.float64))


@dataclass(frozen=True)
class Divergence:
    """A reset of the model: at sample time ``t`` (s) the state left its bounds."""

    t: float
    reason: str


@dataclass
class StepResult:
    """Frames (rows per ``models.frame.COLUMNS``) and any resets during one call.

    ``frames`` are instantaneous; ``mean`` (with ``average=True``) holds the same rows
    averaged over the substeps since the previous output instant (anti-aliased).
    """

    frames: np.ndarray
    resets: list[Divergence] = field(default_factory=list)
    mean: np.ndarray | None = None


class Stepper:
    """Fixed-substep integration of the 4DOF (or 2DOF) model driven by flywheel speed.

    ``h_max`` is the largest internal substep (s), lowered to the model's stability bound
    (``stable_step``) where that is smaller; ``n_out`` frames are produced per input
    interval (1: one per sample, at its stamp).
    """

    def __init__(
        self,
        params: DrivelineParams,
        model: str = "4dof",
        h_max: float = DEFAULT_H_MAX,
        n_out: int = 1,
        average: bool = False,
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
        self.x = np.zeros(self._model.NSTATE)
        self.t: float | None = None  # time of the last sample taken (s)
        self.omega0 = 0.0
        self.theta0 = 0.0
        self.reset_count = 0

    @property
    def started(self) -> bool:
        return self.t is not None

    def reset(self, t: float, omega0: float, theta0: float | None = None) -> None:
        """Restart at time t (s) in drag equilibrium at flywheel speed omega0 (rad/s)."""
        self.x = self._model.equilibrium(self.params, float(omega0))
        self.t = float(t)
        self.omega0 = float(omega0)
        if theta0 is not None:
            self.theta0 = float(theta0)

    def step(self, t: np.ndarray | float, omega0: np.ndarray | float) -> StepResult:
        """Advance through samples with strictly increasing stamps t (s), speeds omega0 (rad/s).

        The first sample ever taken only sets the initial equilibrium and yields its frame.
        """
        ts, ws = as_samples(t, omega0)
        chunks: list[np.ndarray] = []
        means: list[np.ndarray] = []
        resets: list[Divergence] = []
        if ts.size and self.t is None:
            self.reset(ts[0], ws[0])
            chunks.append(self.frame_now())
            means.append(chunks[-1])
            ts, ws = ts[1:], ws[1:]
        while ts.size:
            if ts[0] <= self.t or (ts.size > 1 and np.any(np.diff(ts) <= 0)):
                raise ValueError("sample stamps must increase strictly")
            out = np.empty((ts.size * self.n_out, F.NCOL))
            mean = np.empty((out.shape[0] if self.average else 0, F.NCOL))
            k_bad, theta0 = advance(
                MODEL_CODES[self.model_name], self.x, self._p, self._limits,
                self.t, self.omega0, self.theta0, ts, ws, self.h_max, self.n_out, out, mean,
            )
            done = ts.size if k_bad < 0 else k_bad
            chunks.append(out[: done * self.n_out])
            means.append(mean[: done * self.n_out])
            self.theta0 = theta0
            if k_bad < 0:
                self.t, self.omega0 = float(ts[-1]), float(ws[-1])
                break
            resets.append(Divergence(float(ts[k_bad]), self._describe(self.x)))
            self.reset_count += 1
            self.reset(ts[k_bad], ws[k_bad])
            ts, ws = ts[k_bad + 1:], ws[k_bad + 1:]
        mean_frames = F.joined(means) if self.average else None
        return StepResult(F.joined(chunks), resets, mean_frames)

    def frame_now(self) -> np.ndarray:
        """The frame (1 row) of the current state at the last sample time."""
        row = np.zeros((1, F.NCOL))
        row[0, F.T], row[0, F.THETA0], row[0, F.OMEGA0] = self.t, self.theta0, self.omega0
        self._model.write_frame(self.x, self.omega0, self._p, row[0])
        return row

    def _describe(self, x: np.ndarray) -> str:
        if not np.all(np.isfinite(x)):
            return "state not finite"
        i = int(np.argmax(np.abs(x) / self._limits))
        return f"state component {i} = {x[i]:.3g} beyond its bound {self._limits[i]:.3g}"

