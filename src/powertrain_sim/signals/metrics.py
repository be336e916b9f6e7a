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

``transient_metrics`` computes them in one pass of numpy over a window; ``RunningMetrics``
accumulates the same sums sample by sample (in compiled code, so that its values do not
depend on how the samples were split into blocks). On the same samples both agree: max,
min and t_max exactly, the rattle sums to rounding (~1e-15 relative).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
from numba import njit

from ..elements.backlash import contact_loss, departure
from ..models import frame as F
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


def _window(frames: np.ndarray, window: tuple[float, float] | None) -> np.ndarray:
    if window is None:
        return frames
    t = frames[:, F.T]
    return frames[(t >= window[0]) & (t <= window[1])]


def _departures(frames: np.ndarray, b: float) -> np.ndarray:
    """(n, 2) departures from nominal contact of the pairs 2-3 and 3-4 (m)."""
    return np.column_stack([
        contact_loss(np.ascontiguousarray(frames[:, F.DELTA23]), +1.0, b),
        contact_loss(np.ascontiguousarray(frames[:, F.DELTA34]), -1.0, b),
    ])


def _rattle(sum_sq: np.ndarray, n: np.ndarray | int, b: float) -> np.ndarray:
    """Eqs. (8)-(9) from the sum of squared departures over n samples (%)."""
    if b == 0.0:
        return np.zeros_like(sum_sq)
    return np.sqrt(sum_sq / n) / b * 100.0


def transient_metrics(
    frames: np.ndarray, b: float, window: tuple[float, float] | None = None
) -> TransientMetrics:
    """Batch metrics of frame rows within ``window`` (s, inclusive); b is the backlash (m)."""
    fr = _window(frames, window)
    if fr.shape[0] == 0:
        raise ValueError("no samples in the metrics window")
    w = fr[:, F.OMEGA0] - fr[:, F.OMEGA1]
    dev = _departures(fr, b)
    rattle = _rattle(np.sum(dev**2, axis=0), fr.shape[0], b)
    loss = np.count_nonzero(dev, axis=0) / fr.shape[0]
    return TransientMetrics(
        float(w.max()), float(w.min()), float(w.max() - w.min()),
        float(fr[np.argmax(np.abs(w)), F.T]),
        float(rattle[0]), float(rattle[1]), float(loss[0]), float(loss[1]), int(fr.shape[0]),
    )


@njit(cache=True, error_model="numpy")
def _accumulate(frames: np.ndarray, b: float, state: np.ndarray, out: np.ndarray) -> None:
    """Sequential update, so that any split of the samples into blocks gives the same bits.

    state = [max, min, sum_sq23, sum_sq34, n, n_loss23, n_loss34, |w|max, t_max];
    out rows = running [max - min, rattle_23, rattle_34] after each frame.
    """
    for i in range(frames.shape[0]):
        w = frames[i, F.OMEGA0] - frames[i, F.OMEGA1]
        d23 = departure(frames[i, F.DELTA23], 1.0, b)
        d34 = departure(frames[i, F.DELTA34], -1.0, b)
        state[0] = max(state[0], w)
        state[1] = min(state[1], w)
        state[2] += d23 * d23
        state[3] += d34 * d34
        state[4] += 1.0
        state[5] += d23 != 0.0
        state[6] += d34 != 0.0
        if abs(w) > state[7]:
            state[7], state[8] = abs(w), frames[i, F.T]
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
        self._state = np.array([-np.inf, np.inf, 0.0, 0.0, 0.0, 0.0, 0.0, -np.inf, np.nan])

    @property
    def n(self) -> int:
        return int(self._state[4])

    def update(self, frames: np.ndarray) -> dict[str, np.ndarray]:
        """Take frame rows; return the running values after each row (for publishing)."""
        run = np.empty((frames.shape[0], 3))
        _accumulate(frames, self.b, self._state, run)
        return {"theta01_dot_pp": run[:, 0], "rattle_23": run[:, 1], "rattle_34": run[:, 2]}

    def value(self) -> TransientMetrics:
        s = self._state
        if self.n == 0:
            raise ValueError("no samples in the metrics window")
        rattle = _rattle(s[2:4], self.n, self.b)
        return TransientMetrics(
            float(s[0]), float(s[1]), float(s[0] - s[1]), float(s[8]),
            float(rattle[0]), float(rattle[1]), float(s[5] / s[4]), float(s[6] / s[4]), self.n,
        )
