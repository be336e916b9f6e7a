"""What the live recording costs on disk at 1 kHz: bytes per hour with and without zstd
chunks, and the files a split gives.

    .venv/bin/python tools/measure_recording.py [--seconds 120] [--noise-rpm 0.5]

Feeds the live session (``LiveSession``, the node's recording path, no DDS) a start-up
followed by idle, 1 kHz JointState input with white speed noise of ``--noise-rpm`` (a
real sensor's; a noiseless synthetic signal compresses better than any vehicle's), one
sample per drain as the node steps on arrival, with /diagnostics-sized messages once a
second; records with ``record_compression`` none and zstd, and prints JSON: bytes, bytes
per hour, MiB/h, the zstd ratio, and the files per hour for a few ``max_bag_size`` and
``max_bag_duration`` settings (from the measured rate).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from powertrain_sim.bag.cdr import JointStateLayout
from powertrain_sim.live.monitor import Monitor
from powertrain_sim.live.session import DIAGNOSTICS, InputSpec, LiveSession, RecordingSpec
from powertrain_sim.outputs import OUTPUT_TOPICS
from powertrain_sim.params import load_params
from powertrain_sim.resources import config_path
from powertrain_sim.signals.inputs import RPM, startup_trace

T0 = 1_767_225_600_000_000_000
DIAG_BYTES = 1400  # a /diagnostics message of the node (~45 key/values), as CDR


def record(seconds: float, noise_rpm: float, compression: str, tmp: Path) -> dict:
    params = load_params(config_path("truck_4dof.yaml"))
    trace = startup_trace(duration_s=seconds)
    rng = np.random.default_rng(1)
    w = trace.omega0 + rng.normal(0.0, noise_rpm * RPM, trace.omega0.size)
    ns = T0 + np.round(trace.t * 1e9).astype(np.int64)
    raws = JointStateLayout.build(("flywheel",)).encode(
        ns, np.zeros((ns.size, 1)), w[:, None], np.zeros((ns.size, 1)))
    names = {n: "/" + n for n, _ in OUTPUT_TOPICS}
    rec = RecordingSpec(tmp / compression, "/flywheel/joint_states", True, names, {},
                        compression=compression)
    now = [T0]
    s = LiveSession(Monitor(params), InputSpec(), lambda: now[0], time.monotonic,
                    lambda _t, _e: None, rec)
    diag = bytes(DIAG_BYTES)
    t_wall = time.perf_counter()
    for i, raw in enumerate(raws):
        now[0] = int(ns[i])
        s.receive(raw)
        s.drain(lambda _m: None)
        if i % 1000 == 0:
            s.emit(DIAGNOSTICS[0], now[0], diag)
    wall = time.perf_counter() - t_wall
    bag = s.close(lambda _m: None)
    assert bag is not None
    size = sum(f.stat().st_size for f in bag.glob("*.mcap"))
    per_h = size * 3600.0 / seconds
    return {"compression": compression or "none", "seconds": seconds, "bytes": size,
            "bytes_per_hour": round(per_h), "MiB_per_hour": round(per_h / 2**20, 1),
            "wall_s_per_recorded_s": round(wall / seconds, 4)}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=120.0)
    ap.add_argument("--noise-rpm", type=float, default=0.5)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="powertrain_rec_") as tmp:
        runs = [record(args.seconds, args.noise_rpm, c, Path(tmp)) for c in ("", "zstd")]
    splits = {}
    for run in runs:
        per_h = run["bytes_per_hour"]
        key = run["compression"]
        splits[key] = {
            **{f"max_bag_size={size:g}": math.ceil(per_h / size) for size in (1e8, 1e9, 4e9)},
            **{f"max_bag_duration={d:g}": math.ceil(3600 / d) for d in (60, 300, 900)},
        }
    print(json.dumps({"input_rate_hz": 1000.0, "noise_rpm": args.noise_rpm, "runs": runs,
                      "zstd_ratio": round(runs[0]["bytes"] / runs[1]["bytes"], 2),
                      "files_per_hour": splits}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
