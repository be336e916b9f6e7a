"""Benchmark of ``estimate``: bag in, bag out on a synthetic 1 kHz start-up bag."""

from __future__ import annotations

import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from ..integrate import Stepper
from ..offline import estimate_bag, synth_bag
from ..params import DrivelineParams
from ..signals import startup_trace
from . import machine

DURATION_S = 60.0


def run_estimate_bench(params: DrivelineParams, duration_s: float = DURATION_S) -> dict[str, Any]:
    """Bag in, bag out on a synthetic ``duration_s`` 1 kHz start-up bag, in a temporary folder:
    reading, estimation, serialisation and writing, wall-clock."""
    with tempfile.TemporaryDirectory(prefix="ptsim-bench-") as tmp:
        bag = Path(tmp) / "in"
        synth_bag(startup_trace(duration_s=duration_s), bag)
        Stepper(params, average=True).step(np.arange(3) * 1e-3, np.ones(3))  # load the kernel
        res = estimate_bag(bag, Path(tmp) / "out", params)
        size = sum(f.stat().st_size for f in (Path(tmp) / "out").iterdir())
    s = res.summary
    return {"estimate_real_time_factor": s["real_time_factor"], "estimate_wall_s": s["wall_s"],
            "input_duration_s": s["duration_s"], "messages_written": s["messages_written"],
            "output_bag_bytes": size, "machine": machine()}
