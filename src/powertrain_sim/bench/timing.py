"""The one timing helper of the benchmarks."""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import numpy as np


def best_of(fn: Callable[[], Any], repeat: int,
            clock: Callable[[], float] = time.perf_counter) -> tuple[float, Any]:
    """The least time of ``repeat`` calls of ``fn`` (the least disturbed by other load) on
    ``clock``, and the last call's result. ``time.thread_time`` counts only the CPU this
    thread used: a figure "on one core" that another process's load does not change."""
    best, out = np.inf, None
    for _ in range(repeat):
        t0 = clock()
        out = fn()
        best = min(best, clock() - t0)
    return best, out
