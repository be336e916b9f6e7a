"""What the fit compares: the measured minus the model's hub speed, averaged over short windows.

A recording (``Recording``) is the flywheel speed at its stamps and the measured clutch-hub
speed at the same stamps (NaN where there is none). ``HubFeatures`` drives the project's
``Estimator`` with the flywheel speed, takes the model's hub speed omega1 at the stamps
and returns, per window of ``window_s`` (default 5 ms), the mean of measured minus model
over the samples that have a measurement, times sqrt(samples in the window): with white
measurement noise of sigma per sample every feature then has noise sigma, so the
least-squares cost is the likelihood's and its Jacobian gives the covariance.

Why windows (docs/model.md, "Fitting"): a rattling response has branch jumps, impacts that
happen or not on a cycle with a small change of a parameter; they ring the input shaft
(446 Hz) and the meshes (kHz), far above the clutch modes (12 and 52 Hz) that the
parameters under test set. A 5 ms mean passes 0-100 Hz and averages the ringing away, so
the features (and their finite-difference Jacobian) move smoothly with the parameters
where the pointwise residual jumps.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import interrupt
from ..bag import HUB_JOINT, HUB_TOPIC, BagError, bag_summary, read_flywheel
from ..estimator import Estimator
from ..models import frame as F
from ..offline import hub_at_stamps
from ..params import DrivelineParams

WINDOW_S = 0.005  # s, the features' averaging window


@dataclass(frozen=True)
class Recording:
    """Flywheel speed and measured hub speed (rad/s, NaN: none) at int64-ns stamps."""

    stamps_ns: np.ndarray
    omega0: np.ndarray
    hub: np.ndarray
    name: str = "recording"


def read_recording(bag: str | Path, input_topic: str | None = None,
                   joint: str = "flywheel") -> Recording:
    """The flywheel and the measured hub speed of a bag; a bag without one: ``BagError``."""
    topics = {t["topic"]: t["count"] for t in bag_summary(bag)["topics"]}
    if not topics.get(HUB_TOPIC):
        raise BagError(f"{bag}: fit needs a measured hub speed on {HUB_TOPIC}; the bag has none")
    src = read_flywheel(bag, input_topic, joint)
    hub = hub_at_stamps(read_flywheel(bag, HUB_TOPIC, HUB_JOINT), src.stamps_ns)
    return Recording(src.stamps_ns, src.omega0, hub, Path(bag).name)


def within(rec: Recording, span: tuple[float, float]) -> Recording:
    """The samples from span[0] to span[1] s after the recording's first stamp."""
    t = (rec.stamps_ns - rec.stamps_ns.min()) * 1e-9
    keep = (t >= span[0]) & (t <= span[1])
    if keep.sum() < 2:
        raise ValueError(f"--span {span[0]:g} {span[1]:g}: fewer than two samples inside")
    return Recording(rec.stamps_ns[keep], rec.omega0[keep], rec.hub[keep], rec.name)


def noise_estimate(hub: np.ndarray) -> float:
    """Robust rms of white noise on a smooth signal: 1.4826 MAD of the second differences,
    over sqrt(6) (the variance of y[k+1] - 2 y[k] + y[k-1] is 6 sigma^2)."""
    d2 = np.diff(hub[np.isfinite(hub)], 2)
    if d2.size < 3:
        return float("nan")
    return float(1.4826 * np.median(np.abs(d2 - np.median(d2))) / np.sqrt(6.0))


class HubFeatures:
    """The fit's residual vector of a parameter set on one recording (see module doc)."""

    def __init__(self, rec: Recording, window_s: float = WINDOW_S) -> None:
        if not window_s > 0:
            raise ValueError(f"window {window_s!r} s: must be > 0")
        ns = np.asarray(rec.stamps_ns, dtype=np.int64)
        if ns.size < 2:
            raise ValueError(f"{rec.name}: fewer than two samples")
        self.rec = rec
        self.window_s = float(window_s)
        has = np.isfinite(rec.hub)
        bins = (ns - ns.min()) // max(1, round(window_s * 1e9))
        _, self._bin = np.unique(bins[has], return_inverse=True)
        self._has = has
        self._count = np.bincount(self._bin).astype(np.float64)
        if self._count.size < 2:
            raise ValueError(f"{rec.name}: the measured hub speed fills fewer than two windows")
        self._meas = np.bincount(self._bin, weights=rec.hub[has]) / self._count
        self._weight = np.sqrt(self._count)
        self.evaluations = 0

    @property
    def size(self) -> int:
        """Number of features (windows with a measurement)."""
        return int(self._count.size)

    def model_hub(self, params: DrivelineParams) -> np.ndarray:
        """The model's hub speed omega1 at every stamp (NaN where the input gate took none)."""
        est = Estimator(params)
        block = est.push_ns(self.rec.stamps_ns, self.rec.omega0)
        est.finish()
        out = np.full(self.rec.stamps_ns.shape, np.nan)
        fs = block.stamps_ns
        idx = np.clip(np.searchsorted(fs, self.rec.stamps_ns), 0, max(0, fs.size - 1))
        hit = fs.size > 0
        if hit:
            ok = fs[idx] == self.rec.stamps_ns
            out[ok] = block.frames[idx[ok], F.OMEGA1]
        return out

    def residual(self, params: DrivelineParams) -> np.ndarray:
        """Per window: (mean measured - mean model hub speed) * sqrt(samples), rad/s."""
        interrupt.check()  # a fit runs the model hundreds of times: Ctrl-C stops between
        self.evaluations += 1
        model = self.model_hub(params)[self._has]
        model = np.where(np.isfinite(model), model, self.rec.hub[self._has])  # gate-rejected
        mean = np.bincount(self._bin, weights=model) / self._count
        return (self._meas - mean) * self._weight
