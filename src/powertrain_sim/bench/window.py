"""Benchmark of the live metrics: sliding-window metrics per row, order tracker per column."""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from ..estimator import Estimator
from ..models import frame as F
from ..params import DrivelineParams
from ..signals import startup_trace
from ..signals.orders import OrderTracker, clutch_band_hz, encode_columns
from ..signals.window import WindowedMetrics
from . import machine

DURATION_S = 20.0
WINDOWS_S = (0.25, 1.5, 15.0)


def run_window_bench(params: DrivelineParams, duration_s: float = DURATION_S,
                     repeats: int = 5) -> dict[str, Any]:
    """Per-row cost of ``WindowedMetrics`` (rows in one block, and one row per call) for
    several window lengths (O(1) amortised: flat in the length), best of ``repeats``; the
    order tracker's cost per row without and with a finished column (p50)."""
    tr = startup_trace(duration_s=duration_s)
    block = Estimator(params).push(tr.t, tr.omega0)
    fr, sub = block.frames, block.sub
    assert sub is not None  # the 4DOF stepper gives its records
    n_one = min(3000, fr.shape[0])
    out: dict[str, Any] = {"rows": int(fr.shape[0])}
    for width in WINDOWS_S:
        blk = one = np.inf
        for _ in range(repeats):
            wm = WindowedMetrics(params.b, width)
            t0 = time.perf_counter()
            wm.update(fr, sub)
            blk = min(blk, (time.perf_counter() - t0) / fr.shape[0])
            wm.reset()
            t0 = time.perf_counter()
            for i in range(n_one):
                wm.update(fr[i:i + 1], sub[i:i + 1])
            one = min(one, (time.perf_counter() - t0) / n_one)
        out[f"window_{width:g}s_per_row_in_block_us"] = blk * 1e6
        out[f"window_{width:g}s_per_row_single_call_us"] = one * 1e6
    tracker = OrderTracker(clutch_band_hz(params))
    pub = block.published
    t, x, w = fr[:, F.T], pub[:, F.OMEGA0] - pub[:, F.OMEGA1], pub[:, F.OMEGA0]
    tracker.update(t[:300], x[:300], w[:300])
    plain: list[float] = []
    with_col: list[float] = []
    for i in range(300, fr.shape[0]):
        t0 = time.perf_counter()
        cols = tracker.update(t[i:i + 1], x[i:i + 1], w[i:i + 1])
        if cols:
            encode_columns(cols, 0)
        (with_col if cols else plain).append(time.perf_counter() - t0)
    out["orders_per_row_p50_us"] = float(np.percentile(plain, 50) * 1e6)
    out["orders_per_column_row_p50_us"] = float(np.percentile(with_col, 50) * 1e6) if with_col else None
    out["orders_columns_per_s"] = 1.0 / tracker.period_s
    out["machine"] = machine()
    return out
