"""Metric records at the integrator's resolution (columns: ``frame.SUB_COLUMNS``).

The kernel adds every substep end to the record of its output interval; the metrics of
signals/metrics.py reduce the records. ``frame_records`` makes the same records from
frames, one per frame, for recordings and references (at the substep rate and with
instantaneous frames, the two are identical).
"""

from __future__ import annotations

import numpy as np

from .._jit import njit
from ..elements.backlash import departure
from . import frame as F


@njit(cache=True, inline="always", error_model="numpy")
def record_clear(rec: np.ndarray) -> None:
    rec[F.SUB_N] = 0.0
    rec[F.SUB_MAX] = -np.inf
    rec[F.SUB_TMAX] = np.nan
    rec[F.SUB_MIN] = np.inf
    rec[F.SUB_TMIN] = np.nan
    for c in range(F.SUB_SQ23, F.NSUB):
        rec[c] = 0.0


@njit(cache=True, inline="always", error_model="numpy")
def record_add(rec: np.ndarray, t: float, w: float, d23: float, d34: float, b: float) -> None:
    """Add one substep end (time t, dtheta01 w, mesh displacements) to a metric record."""
    rec[F.SUB_N] += 1.0
    if w > rec[F.SUB_MAX]:
        rec[F.SUB_MAX], rec[F.SUB_TMAX] = w, t
    if w < rec[F.SUB_MIN]:
        rec[F.SUB_MIN], rec[F.SUB_TMIN] = w, t
    e23 = departure(d23, 1.0, b)
    e34 = departure(d34, -1.0, b)
    rec[F.SUB_SQ23] += e23 * e23
    rec[F.SUB_SQ34] += e34 * e34
    rec[F.SUB_LOSS23] += e23 != 0.0
    rec[F.SUB_LOSS34] += e34 != 0.0


@njit(cache=True, error_model="numpy")
def frame_records(frames: np.ndarray, b: float, sub: np.ndarray) -> None:
    """Metric records of frames taken as substep ends, one each (instantaneous frames at
    the substep rate give the kernel's records exactly)."""
    rec = np.empty(F.NSUB)
    for i in range(frames.shape[0]):
        record_clear(rec)
        record_add(rec, frames[i, F.T], frames[i, F.OMEGA0] - frames[i, F.OMEGA1],
                frames[i, F.DELTA23], frames[i, F.DELTA34], b)
        for c in range(F.NSUB):
            sub[i, c] = rec[c]
