"""Benchmark of ``fleet``: synthetic bags through a local Dask cluster with 1 and 2 workers.

Throughput is bag-seconds (input duration) per wall second of the whole run (cluster
start, warm-up, bags, table and page). The distribution's overhead per bag is the worker
time not spent in a bag's own work: (workers x wall - sum of per-bag work) / bags, with
and without the cluster's start and warm-up. The kernels are compiled into numba's disk
cache first, in this process, so that the first cluster does not pay for compiling them.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import Any

from ..fleet import FleetOptions, run_fleet
from ..fleet.inputs import refs
from ..fleet.work import warm_up
from ..offline import synth_bag
from ..params import DrivelineParams
from ..signals import shutdown_trace, startup_trace
from . import machine

DURATION_S = 20.0
BAGS = 40
WORKERS = (1, 2)


def run_fleet_bench(params: DrivelineParams, duration_s: float = DURATION_S,
                    bags: int = BAGS) -> dict[str, Any]:
    out: dict[str, Any] = {"bags": bags, "bag_duration_s": duration_s,
                           "load_average_before": list(os.getloadavg())}
    with tempfile.TemporaryDirectory(prefix="ptsim-bench-fleet-") as tmp:
        paths = []
        for i in range(bags):  # start-ups and shut-downs, alternately
            make = startup_trace if i % 2 == 0 else shutdown_trace
            p = Path(tmp) / "bags" / f"bag{i:03d}"
            synth_bag(make(duration_s=duration_s), p)
            paths.append(p)
        jobs = refs(paths)
        warm_up(params)  # compiles the kernels into the disk cache: no worker compiles them
        for w in WORKERS:
            out[f"w{w}_load_average_before"] = list(os.getloadavg())
            s = run_fleet(jobs, FleetOptions(Path(tmp) / f"out{w}", params, workers=w))
            if s.ok != bags:
                raise RuntimeError(f"bench fleet: {s.failed} of {bags} bags failed")
            steady = s.wall_s - s.start_s
            out |= {f"w{w}_wall_s": s.wall_s, f"w{w}_start_s": s.start_s,
                    f"w{w}_finish_s": s.finish_s,
                    f"w{w}_work_s_sum": s.work_s, f"w{w}_work_s_per_bag": s.work_s / bags,
                    f"w{w}_work_cpu_s_per_bag": s.cpu_s / bags,
                    f"w{w}_bag_s_per_wall_s": s.bag_seconds / s.wall_s,
                    f"w{w}_overhead_s_per_bag": (w * s.wall_s - s.work_s) / bags,
                    f"w{w}_overhead_s_per_bag_after_start": (w * steady - s.work_s) / bags}
    out["speedup_2_over_1"] = out["w2_bag_s_per_wall_s"] / out["w1_bag_s_per_wall_s"]
    out["meets_speedup_1_7"] = out["speedup_2_over_1"] >= 1.7
    out["meets_overhead_0_2_s"] = out["w2_overhead_s_per_bag"] <= 0.2
    out["load_average_after"] = list(os.getloadavg())
    out["cpus"] = os.cpu_count()
    out["machine"] = machine()
    return out
