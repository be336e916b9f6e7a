"""RSS soak: the live node recording a 1 kHz stream for a long time, its memory sampled.

    .venv/bin/python tools/rss_soak.py --minutes 30 [--rate 1000] [--max-bag-duration 300]
        [--max-bag-size 0] [--compression none] [--keep DIR] [--no-record]

Spawns ``powertrain-sim node`` recording (split as asked) into a temporary folder, feeds it
JointState samples at ``--rate`` over real DDS (localhost, its own domain) from another
process (``bench.node``'s publisher, its ``engine`` input since 2026-12-25), and reads the
node's resident set size (/proc/PID/status VmRSS, and its anonymous part RssAnon, where a
leak would show; the node's and its recording process's together, since 2026-12-25 when
the writer moved there) when the stream starts and every minute. Prints JSON:
both at start and each minute (MB), their slopes over the run and over its second half
(kB/min, a least-squares fit), the node's accepted count from
/diagnostics against the sent count, and the bag's files and bytes. The bag is deleted
unless ``--keep`` names where to move it. Loads one core for the whole run: run it alone.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def recorder_pid(node_pid: int) -> int | None:
    """The node's recording process (bag/recorder_process.py), a child of the node."""
    for task in Path(f"/proc/{node_pid}/task").iterdir():
        for child in (task / "children").read_text().split():
            cmd = Path(f"/proc/{child}/cmdline").read_bytes()
            if b"powertrain_sim.bag.recorder_process" in cmd:
                return int(child)
    return None


def both_kb(node_pid: int, rec_pid: int | None, key: str = "VmRSS") -> tuple[int, int]:
    """(node, its recording process) in kB; the recording's 0 where there is none."""
    return rss_kb(node_pid, key), rss_kb(rec_pid, key) if rec_pid else 0


def rss_kb(pid: int, key: str = "VmRSS") -> int:
    """VmRSS, or RssAnon (the heap and anonymous maps: what a leak grows) or RssFile (pages
    of mapped files, libraries' code mostly: faulted in as code paths are first run, and
    dropped again under memory pressure), in kB."""
    with open(f"/proc/{pid}/status") as fh:
        for line in fh:
            if line.startswith(key + ":"):
                return int(line.split()[1])
    raise RuntimeError(f"no {key}")


def slope_kb_per_min(minutes: list[float], kb: list[int]) -> float | None:
    if len(kb) < 2:
        return None
    return float(np.polyfit(np.array(minutes), np.array(kb, dtype=float), 1)[0])


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=30.0)
    ap.add_argument("--rate", type=float, default=1000.0)
    ap.add_argument("--max-bag-duration", type=float, default=300.0)
    ap.add_argument("--max-bag-size", type=float, default=0.0)
    ap.add_argument("--compression", choices=("none", "zstd"), default="none")
    ap.add_argument("--keep", type=Path, default=None)
    ap.add_argument("--no-record", action="store_true", help="the node without recording (baseline)")
    args = ap.parse_args()

    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray

    from powertrain_sim.bench.node import PUBLISHER

    os.environ.setdefault("ROS_DOMAIN_ID", str(180 + os.getpid() % 50))
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    tmp = Path(tempfile.mkdtemp(prefix="powertrain_rss_"))
    node = subprocess.Popen(
        [sys.executable, "-m", "powertrain_sim", "node", "--ros-args",
         "-p", "record_dir:=''" if args.no_record else f"record_dir:={tmp}",
         "-p", f"max_bag_duration:={args.max_bag_duration}",
         "-p", f"max_bag_size:={args.max_bag_size}", "-p", f"record_compression:={args.compression}"],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, cwd=ROOT)
    rclpy.init()
    probe = rclpy.create_node("powertrain_rss_soak")
    diag: dict[str, str] = {}

    def on_diag(msg: DiagnosticArray) -> None:
        for st in msg.status:
            if st.name.endswith("estimator"):
                diag.update({kv.key: kv.value for kv in st.values})

    probe.create_subscription(DiagnosticArray, "/diagnostics", on_diag, 10)
    n = int(args.rate * args.minutes * 60)
    pub = None
    try:
        end = time.monotonic() + 90
        while not diag:
            rclpy.spin_once(probe, timeout_sec=0.1)
            if time.monotonic() > end:
                raise RuntimeError("the node did not come up within 90 s")
        pub = subprocess.Popen([sys.executable, "-c", PUBLISHER, str(args.rate), str(n), "engine"],
                               stdout=subprocess.PIPE, text=True)
        while int(diag.get("input_accepted", "0")) == 0:
            rclpy.spin_once(probe, timeout_sec=0.1)
        t0 = time.monotonic()
        # the recording's process holds the writer's memory: the two are counted together
        rec = None if args.no_record else recorder_pid(node.pid)
        minutes, kb, anon, rec_kb = [0.0], [], [], []

        def sample() -> None:
            own, its = both_kb(node.pid, rec)
            kb.append(own + its)
            rec_kb.append(its)
            anon.append(sum(both_kb(node.pid, rec, "RssAnon")))

        sample()
        print(json.dumps({"minute": 0, "rss_mb": kb[0] / 1e3}), file=sys.stderr, flush=True)
        k = 1
        while pub.poll() is None:
            rclpy.spin_once(probe, timeout_sec=0.2)
            if time.monotonic() - t0 >= 60 * k:
                minutes.append((time.monotonic() - t0) / 60)
                sample()
                print(json.dumps({"minute": k, "rss_mb": kb[-1] / 1e3, "anon_mb": anon[-1] / 1e3,
                                  "accepted": diag.get(
                    "input_accepted"), "files": diag.get("recording_files")}), file=sys.stderr,
                    flush=True)
                k += 1
        for _ in range(30):  # the last /diagnostics after the stream
            rclpy.spin_once(probe, timeout_sec=0.1)
    finally:
        if pub is not None and pub.poll() is None:
            pub.kill()
        probe.destroy_node()
        rclpy.shutdown()
        node.send_signal(signal.SIGINT)
        node.wait(timeout=60)
    bag = next(tmp.iterdir(), tmp)
    files = sorted(p.name for p in bag.glob("*.mcap"))
    half = len(kb) // 2
    result = {
        "rate_hz": args.rate, "minutes": args.minutes, "recording": not args.no_record,
        "max_bag_duration_s": args.max_bag_duration,
        "max_bag_size_bytes": args.max_bag_size, "compression": args.compression,
        "rss_start_mb": kb[0] / 1e3, "rss_end_mb": kb[-1] / 1e3,
        "rss_max_minus_start_mb": (max(kb) - kb[0]) / 1e3,
        "rss_mb_per_minute": [round(v / 1e3, 2) for v in kb],
        "recording_process_rss_mb_per_minute": [round(v / 1e3, 2) for v in rec_kb],
        "slope_kb_per_min": slope_kb_per_min(minutes, kb),
        "slope_kb_per_min_second_half": slope_kb_per_min(minutes[half:], kb[half:]),
        "anon_start_mb": anon[0] / 1e3, "anon_end_mb": anon[-1] / 1e3,
        "anon_mb_per_minute": [round(v / 1e3, 2) for v in anon],
        "anon_slope_kb_per_min": slope_kb_per_min(minutes, anon),
        "anon_slope_kb_per_min_second_half": slope_kb_per_min(minutes[half:], anon[half:]),
        "sent": n, "accepted_by_node": int(diag.get("input_accepted", "0")),
        "node_exit": node.returncode, "bag_files": len(files),
        "bag_bytes": sum((bag / f).stat().st_size for f in files),
    }
    if args.keep and files:
        shutil.move(str(bag), str(args.keep))
    shutil.rmtree(tmp, ignore_errors=True)
    print(json.dumps(result, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
