"""The live node's per-sample path without DDS: where its slow samples are.

    .venv/bin/python tools/live_path_tail.py [--mode observer|open-loop] [--samples 6000]
        [--paced] [--record]

Feeds a ``LiveSession`` (the node's path: decode, step, metrics, orders, encode) the
``bench node`` engine input one sample at a time, as the node steps on arrival: in observer
mode the hub message first, as the benchmark's publisher sends it. Times each sample from
its receipt to the publish callback and to the end of its drain, on the thread's CPU clock
(preemption and the hypervisor's steal left out) and, with ``--paced`` (a sample due every
1 ms, as the node waits for DDS), also on the wall clock, and each sample's delay from
its place on a 1 ms grid to its publish (``grid_to_publish``: the node's stamp -> publish
without DDS; work left over from one sample delays the next). ``--record``: the session
records, as the node does by default (to a temporary folder). Prints JSON: p50/p99/worst of
each after a 1 000-sample warm-up, the samples that brought an order column against the
others, and the 20 costliest samples' indices (a period among them points at its cause).
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np

from powertrain_sim import _jit
from powertrain_sim.bag.cdr import JointStateLayout
from powertrain_sim.estimator import Estimator
from powertrain_sim.live.monitor import Monitor
from powertrain_sim.live.session import InputSpec, LiveSession, RecordingSpec
from powertrain_sim.models import frame as F
from powertrain_sim.observe import Observer
from powertrain_sim.outputs import OUTPUT_TOPICS
from powertrain_sim.params import load_params

WARM = 1000


def _stats(us: np.ndarray) -> dict[str, float]:
    return {"p50_us": round(float(np.percentile(us, 50)), 1),
            "p99_us": round(float(np.percentile(us, 99)), 1), "max_us": round(float(us.max()), 1)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mode", choices=("observer", "open-loop"), default="observer")
    ap.add_argument("--samples", type=int, default=6000)
    ap.add_argument("--paced", action="store_true")
    ap.add_argument("--record", action="store_true")
    args = ap.parse_args()
    if args.samples <= WARM:
        ap.error(f"--samples must be more than the {WARM} of the warm-up")
    n, observer = args.samples, args.mode == "observer"
    _jit.realize()  # numba's dispatchers, as the node's warm-up takes them
    params = load_params(None)
    t = np.arange(n) / 1000.0
    # bench node's engine input: a 4-cylinder's idle, its hub as the model gives it + noise
    fly = 80.0 + 4.0 * np.sin(2 * np.pi * 25.0 * t) + 1.0 * np.sin(2 * np.pi * 50.0 * t)
    hub = (Estimator(params).push(t, fly).frames[:, F.OMEGA1]
           + 0.7 * np.random.default_rng(0).standard_normal(n))
    t0_ns = time.time_ns()
    stamps = t0_ns + np.arange(n, dtype=np.int64) * 1_000_000

    def encode(joint: str, speeds: np.ndarray) -> list[bytes]:
        lay = JointStateLayout.build((joint,))
        return lay.encode(stamps, np.zeros((n, 1)), speeds[:, None], np.zeros((n, 1)))

    fly_raw, hub_raw = encode("flywheel", fly), encode("clutch_hub_joint", hub)
    now = [t0_ns]
    monitor = Monitor(params, estimator=Observer(params) if observer else None)
    folder = tempfile.TemporaryDirectory(prefix="live_path_tail_")
    names = {name: "/" + name for name, _ in OUTPUT_TOPICS}
    rec = (RecordingSpec(Path(folder.name), "/flywheel/joint_states", True, names, {},
                         hub_topic="/clutch_hub/joint_states" if observer else "",
                         uncertainty_topic="/driveline/uncertainty" if observer else "")
           if args.record else None)
    session = LiveSession(monitor, InputSpec(), lambda: now[0], time.monotonic,
                          lambda _text, _err: None, rec)
    session.on_uncertainty = lambda rows: None
    to_publish, to_end, wall = np.zeros(n), np.zeros(n), np.zeros(n)
    grid = np.zeros(n)
    column = np.zeros(n, dtype=bool)
    start = [0.0]
    due = [0.0]

    def publish(_msgs: object) -> None:
        to_publish[i] = time.thread_time() - start[0]
        grid[i] = time.perf_counter() - due[0]

    origin = time.perf_counter()
    for i in range(n):
        now[0] = int(stamps[i])
        due[0] = origin + i * 1e-3
        if args.paced:  # the sample "arrives" at its place on the grid, or now if late
            time.sleep(max(0.0, due[0] - time.perf_counter()))
        w0 = time.perf_counter()
        start[0] = time.thread_time()
        if observer:
            session.receive_hub(hub_raw[i])
        session.receive(fly_raw[i])
        session.drain(publish)
        to_end[i] = time.thread_time() - start[0]
        wall[i] = time.perf_counter() - w0
        column[i] = bool(session.order_messages)
        session.order_messages = []
    session.close(lambda _msgs: None)
    folder.cleanup()
    keep = slice(WARM, n)
    pub_us, end_us, col = to_publish[keep] * 1e6, to_end[keep] * 1e6, column[keep]
    out = {"mode": args.mode, "samples": n - WARM, "paced": args.paced, "record": args.record,
           "cpu_to_publish": _stats(pub_us), "cpu_whole_sample": _stats(end_us),
           "cpu_whole_sample_mean_us": round(float(end_us.mean()), 1),
           "column_samples": int(col.sum()),
           "cpu_to_publish_mean_us": {"column_samples": round(float(pub_us[col].mean()), 1),
                                      "others": round(float(pub_us[~col].mean()), 1)},
           "costliest_samples": sorted(int(k) + WARM for k in np.argsort(end_us)[::-1][:20])}
    if args.paced:
        out["wall_whole_sample"] = _stats(wall[keep] * 1e6)
        out["grid_to_publish"] = _stats(grid[keep] * 1e6)
        late = grid[keep] * 1e6
        out["grid_over_1ms"] = int((late > 1000).sum())
        out["grid_latest_samples"] = sorted(int(k) + WARM for k in np.argsort(late)[::-1][:20])
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
