"""Benchmark of ``analyze`` on the bag ``estimate`` writes for a synthetic start-up."""

from __future__ import annotations

import tempfile
import time
from pathlib import Path
from typing import Any

from ..offline import estimate_bag, synth_bag
from ..params import DrivelineParams
from ..report.analyze import analyze
from ..report.write import write_analysis
from ..signals import startup_trace
from . import machine

DURATION_S = 60.0


def run_analyze_bench(params: DrivelineParams, duration_s: float = DURATION_S) -> dict[str, Any]:
    """``analyze`` (reading, analysis, figures, report) on the bag ``estimate`` writes for a
    synthetic ``duration_s`` 1 kHz start-up, both made first, outside the timing; wall-clock,
    with the default window (the detected start-up) and with the whole recording."""
    out: dict[str, Any] = {}
    with tempfile.TemporaryDirectory(prefix="ptsim-bench-") as tmp:
        bag, est = Path(tmp) / "in", Path(tmp) / "est"
        synth_bag(startup_trace(duration_s=duration_s), bag)
        estimate_bag(bag, est, params)
        for key, window in (("analyze", None), ("analyze_whole", (0.0, duration_s))):
            t0 = time.perf_counter()
            a = analyze(est, params, window=window)
            t1 = time.perf_counter()
            write_analysis(a, Path(tmp) / key)
            t2 = time.perf_counter()
            out |= {f"{key}_wall_s": t2 - t0, f"{key}_numbers_s": t1 - t0,
                    f"{key}_figures_s": t2 - t1, f"{key}_window_s": list(a.window)}
    return {**out, "input_duration_s": duration_s, "frames": int(a.frames.shape[0]),
            "machine": machine()}
