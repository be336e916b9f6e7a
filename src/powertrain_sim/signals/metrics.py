"""Transient metrics of Eqs. (8)-(9), in batch and as streaming accumulators.

- dtheta01_pp = max dtheta01 - min dtheta01 over the window (rad/s).
- Rattle of a gear pair, Eq. (8) as read here:

      rattle = sqrt( sum_loss (delta - delta_c)^2 / n_loss * (n_loss / n) ) / b * 100 %
             = sqrt( sum_loss (delta - delta_c)^2 / n ) / b * 100 %

  with delta_c = +b/2 (headset pair 2-3) or -b/2 (unloaded pair 3-4), the sum over the
  n_loss samples where the pair is off its nominal flank, n all samples of the window.
  The factor (n_loss/n) is read inside the root: the copy's root sign spans it, the result
  is then the RMS over the whole window of the departure from nominal contact (so it does
  not depend on how the samples split into contact and loss), and it stays in [0, ~100] %
  for a pair that at most crosses to the other flank.
- t_max: stamp of the largest |dtheta01| in the window (the paper's "instant of maximum
  amplification").

Samples are the integrator's substep ends, not the output instants (docs/model.md): the
kernel adds every substep end to a record per output row (``models.records``,
``models.frame.SUB_COLUMNS``), so the metrics do not depend on the output rate. A frame
row's record covers (previous output instant, its instant]; a window [t0, t1] takes the
rows stamped within it. Without records (a recording, a reference) each frame counts as
one sample, which gives the kernel's values exactly for instantaneous frames at the
substep rate.

``transient_metrics`` computes them in one pass of numpy over a window; ``RunningMetrics``
accumulates the same sums row by row (in compiled code, so that its values do not
depend on how the samples were split into blocks). On the same records both agree: max,
min and t_max exactly, the rattle sums to rounding (~1e-15 relative).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from .._jit import njit
from ..models import frame as F
from ..models.records import frame_records
from .inputs import RPM


@dataclass(frozen=True)
class TransientMetrics:
    """Metrics over a window; SI units (rad/s, s, %)."""

    theta01_dot_max: float
    theta01_dot_min: float
    theta01_dot_pp: float
    t_max: float
    rattle_23: float
    rattle_34: float
    loss_fraction_23: float
    loss_fraction_34: float
    n: int

    def to_json(self) -> dict[str, float | int]:
        """The CLI's names: speeds in rpm where the key says so."""
        return {
            "theta01_dot_max_rpm": self.theta01_dot_max / RPM,
            "theta01_dot_min_rpm": self.theta01_dot_min / RPM,
            "theta01_dot_pp_rpm": self.theta01_dot_pp / RPM,
            "t_max_s": self.t_max,
            "rattle_23_pct": self.rattle_23,
            "rattle_34_pct": self.rattle_34,
            "loss_fraction_23": self.loss_fraction_23,
            "loss_fraction_34": self.loss_fraction_34,
            "n_samples": self.n,
        }

    def as_dict(self) -> dict[str, float | int]:
        return asdict(self)


def records_of(frames: np.ndarray, b: float) -> np.ndarray:
    """Metric records of frames taken one sample each (for recordings and references)."""
    sub = np.empty((frames.shape[0], F.NSUB))
    frame_records(np.ascontiguousarray(frames), float(b), sub)
    return sub


def _rattle(sum_sq: np.ndarray, n: np.ndarray | float, b: float) -> np.ndarray:
    """Eqs. (8)-(9) from the sum of squared departures over n samples (%)."""
    if b == 0.0:
        return np.zeros_like(sum_sq)
    return np.sqrt(sum_sq / n) / b * 100.0


def transient_metrics(
    frames: np.ndarray, b: float, window: tuple[float, float] | None = None,
    sub: np.ndarray | None = None,
) -> TransientMetrics:
    """Batch metrics of frame rows within ``window`` (s, inclusive); b is the backlash (m).

    ``sub``: the rows' metric records (``StepResult.sub``, ``Block.sub``); without them
    each frame is one sample.
    """
    if sub is None:
        sub = records_of(frames, b)
    if window is not None:
        t = frames[:, F.T]
        keep = (t >= window[0]) & (t <= window[1])
        frames, sub = frames[keep], sub[keep]
    if frames.shape[0] == 0:
        raise ValueError("no samples in the metrics window")
    n = float(np.sum(sub[:, F.SUB_N]))
    i_max = int(np.argmax(sub[:, F.SUB_MAX]))  # first occurrence, as the streaming update
    i_min = int(np.argmin(sub[:, F.SUB_MIN]))
    w_max, w_min = float(sub[i_max, F.SUB_MAX]), float(sub[i_min, F.SUB_MIN])
    t_max = _t_abs_max(w_max, float(sub[i_max, F.SUB_TMAX]), w_min, float(sub[i_min, F.SUB_TMIN]))
    sq = np.sum(sub[:, [F.SUB_SQ23, F.SUB_SQ34]], axis=0)
    rattle = _rattle(sq, n, b)
    loss = np.sum(sub[:, [F.SUB_LOSS23, F.SUB_LOSS34]], axis=0) / n
    return TransientMetrics(
        w_max, w_min, w_max - w_min, t_max,
        float(rattle[0]), float(rattle[1]), float(loss[0]), float(loss[1]), int(n),
    )


@njit(cache=True, inline="always", error_model="numpy")
def _t_abs_max(w_max: float, t_w_max: float, w_min: float, t_w_min: float) -> float:
    """Time of the largest |dtheta01| from the extremes (a tie: the earlier)."""
    if w_max > -w_min:
        return t_w_max
    if -w_min > w_max:
        return t_w_min
    return min(t_w_max, t_w_min)


@njit(cache=True, error_model="numpy")
def _accumulate(sub: np.ndarray, b: float, state: np.ndarray, out: np.ndarray) -> None:
    """Sequential update, so that any split of the rows into blocks gives the same bits.

    state = [max, min, sum_sq23, sum_sq34, n, n_loss23, n_loss34, t_w_max, t_w_min];
    out rows = running [max - min, rattle_23, rattle_34] after each row.
    """
    for i in range(sub.shape[0]):
        if sub[i, F.SUB_MAX] > state[0]:
            state[0], state[7] = sub[i, F.SUB_MAX], sub[i, F.SUB_TMAX]
        if sub[i, F.SUB_MIN] < state[1]:
            state[1], state[8] = sub[i, F.SUB_MIN], sub[i, F.SUB_TMIN]
        state[2] += sub[i, F.SUB_SQ23]
        state[3] += sub[i, F.SUB_SQ34]
        state[4] += sub[i, F.SUB_N]
        state[5] += sub[i, F.SUB_LOSS23]
        state[6] += sub[i, F.SUB_LOSS34]
        out[i, 0] = state[0] - state[1]
        if b > 0.0:
            out[i, 1] = np.sqrt(state[2] / state[4]) / b * 100.0  # Eq. (8)
            out[i, 2] = np.sqrt(state[3] / state[4]) / b * 100.0  # Eq. (9)
        else:
            out[i, 1] = out[i, 2] = 0.0


class RunningMetrics:
    """Streaming accumulator of the window metrics; ``reset`` starts a new window."""

    def __init__(self, b: float) -> None:
        self.b = float(b)
        self.reset()

    def reset(self) -> None:
        self._state = np.array([-np.inf, np.inf, 0.0, 0.0, 0.0, 0.0, 0.0, np.nan, np.nan])

    @property
    def n(self) -> int:
        return int(self._state[4])

    def accumulate_args(self) -> tuple[float, np.ndarray]:
        """``_accumulate``'s b and state, for a compiled caller that passes them on."""
        return self.b, self._state

    def update(self, frames: np.ndarray, sub: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """Take frame rows (and their metric records, else each frame is one sample);
        return the running values after each row (for publishing)."""
        if sub is None:
            sub = records_of(frames, self.b)
        run = np.empty((sub.shape[0], 3))
        _accumulate(np.ascontiguousarray(sub), self.b, self._state, run)
        return {"theta01_dot_pp": run[:, 0], "rattle_23": run[:, 1], "rattle_34": run[:, 2]}

    def value(self) -> TransientMetrics:
        s = self._state
        if self.n == 0:
            raise ValueError("no samples in the metrics window")
        rattle = _rattle(s[2:4], self.n, self.b)
        t_max = _t_abs_max(float(s[0]), float(s[7]), float(s[1]), float(s[8]))
        return TransientMetrics(
            float(s[0]), float(s[1]), float(s[0] - s[1]), t_max,
            float(rattle[0]), float(rattle[1]), float(s[5] / s[4]), float(s[6] / s[4]), self.n,
        )
