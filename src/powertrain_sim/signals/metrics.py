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

``RunningMetrics`` accumulates the same sums sample by sample; on the same samples its
values equal the batch ones (up to summation order: exact max/min, sums to ~1e-15).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from ..elements.backlash import contact_loss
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


def transient_metrics(
    frames: np.ndarray, b: float, window: tuple[float, float] | None = None
) -> TransientMetrics:
    """Batch metrics of frame rows within ``window`` (s, inclusive); b is the backlash (m)."""
    acc = RunningMetrics(b)
    acc.update(_window(frames, window))
    return acc.value()


class RunningMetrics:
    """Streaming accumulator of the window metrics; ``reset`` starts a new window."""

    def __init__(self, b: float) -> None:
        self.b = float(b)
        self.reset()

    def reset(self) -> None:
        self.n = 0
        self.w_max, self.w_min = -np.inf, np.inf
        self.t_max, self.abs_max = float("nan"), -np.inf
        self.sq = np.zeros(2)  # sum of squared departures, pairs 2-3 and 3-4
        self.n_loss = np.zeros(2, dtype=np.int64)

    def update(self, frames: np.ndarray) -> dict[str, np.ndarray]:
        """Take frame rows; return the running values after each row (for publishing)."""
        if frames.shape[0] == 0:
            return {k: np.empty(0) for k in ("theta01_dot_pp", "rattle_23", "rattle_34")}
        w = frames[:, F.OMEGA0] - frames[:, F.OMEGA1]
        dev = np.column_stack([
            contact_loss(frames[:, F.DELTA23], +1.0, self.b),
            contact_loss(frames[:, F.DELTA34], -1.0, self.b),
        ])
        run_max = np.maximum.accumulate(np.concatenate([[self.w_max], w]))[1:]
        run_min = np.minimum.accumulate(np.concatenate([[self.w_min], w]))[1:]
        run_sq = self.sq + np.cumsum(dev**2, axis=0)
        count = self.n + np.arange(1, w.size + 1)
        i = int(np.argmax(np.abs(w)))
        if abs(w[i]) > self.abs_max:
            self.abs_max, self.t_max = float(abs(w[i])), float(frames[i, F.T])
        self.w_max, self.w_min = float(run_max[-1]), float(run_min[-1])
        self.sq = run_sq[-1].copy()
        self.n_loss += np.count_nonzero(dev, axis=0)
        self.n = int(count[-1])
        rattle = self._rattle(run_sq, count[:, None])
        return {"theta01_dot_pp": run_max - run_min,
                "rattle_23": rattle[:, 0], "rattle_34": rattle[:, 1]}

    def _rattle(self, sq: np.ndarray, n: np.ndarray) -> np.ndarray:
        if self.b == 0.0:
            return np.zeros_like(sq)
        return np.sqrt(sq / n) / self.b * 100.0  # Eq. (8), (9)

    def value(self) -> TransientMetrics:
        if self.n == 0:
            raise ValueError("no samples in the metrics window")
        rattle = self._rattle(self.sq, np.array([self.n, self.n]))
        loss = self.n_loss / self.n
        return TransientMetrics(
            self.w_max, self.w_min, self.w_max - self.w_min, self.t_max,
            float(rattle[0]), float(rattle[1]), float(loss[0]), float(loss[1]), self.n,
        )
