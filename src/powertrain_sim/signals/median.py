"""``np.median`` without numpy.ma: ``np.median`` (and ``np.unique``) import numpy.ma for
a NaN check, ~11 ms of a short ``estimate``'s ~0.4 s (docs/performance.md, Start-up)."""

from __future__ import annotations

import numpy as np


def median(x: np.ndarray) -> float:
    """``np.median`` of a finite 1-D array, as numpy computes it (the same bits: the middle
    of a partition, or the mean of the two middle values)."""
    h = x.size // 2
    if x.size % 2:
        return float(np.partition(x, h)[h])
    part = np.partition(x, [h - 1, h])
    return float((part[h - 1] + part[h]) / 2)
