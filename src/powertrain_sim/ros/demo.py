"""The main job on the bundled default: the node and a replay of bags/startup_demo talking
over real DDS, the outputs recorded, both stopped cleanly, the event summary printed."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import rclpy
from diagnostic_msgs.msg import DiagnosticStatus
from std_msgs.msg import Float64

from ..bag import bag_summary
from ..paper import TABLE2
from ..resources import bundled_bag
from .node import EVENTS_QOS


def _spawn(*args: str) -> subprocess.Popen:
    env = {**os.environ}
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    return subprocess.Popen([sys.executable, "-m", "powertrain_sim", *args], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def run_demo(out_dir: Path, rate: float = 1.0, bag: Path | None = None) -> dict:
    bag = Path(bag) if bag is not None else bundled_bag("startup_demo")
    n_in = bag_summary(bag)["messages"]
    out_dir.mkdir(parents=True, exist_ok=True)
    before = set(out_dir.iterdir())
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    rclpy.init()
    listener = rclpy.create_node("powertrain_demo")
    events: list[DiagnosticStatus] = []
    seen = [0]
    subs = [listener.create_subscription(DiagnosticStatus, "driveline/events", events.append,
                                         EVENTS_QOS),
            listener.create_subscription(Float64, "driveline/metrics/theta01_dot_pp",
                                         lambda _m: seen.__setitem__(0, seen[0] + 1), 1000)]
    # simulated time from the replay's /clock: the recording logs the input at its arrival
    # (node clock) and the outputs at their sample stamps, one time base only with the bag's
    node = _spawn("node", "--ros-args", "-p", f"record_dir:={out_dir}", "-p", "use_sim_time:=true")
    try:
        # match our subscriptions to the node before replaying, or the first outputs are missed
        end = time.monotonic() + 30.0
        while (any(s.get_publisher_count() == 0 for s in subs) and node.poll() is None
               and time.monotonic() < end):
            rclpy.spin_once(listener, timeout_sec=0.05)
        print(f"node driveline_estimator started (pid {node.pid}); replaying {bag} at {rate:g}x")
        replay = _spawn("replay", str(bag), "--rate", str(rate), "--clock",
                        "--wait-for-subscribers", "30")
        while replay.poll() is None:
            rclpy.spin_once(listener, timeout_sec=0.05)
        print(replay.stdout.read().strip())
        quiet_since = time.monotonic()
        last = seen[0]
        while seen[0] < n_in and time.monotonic() - quiet_since < 3.0:
            rclpy.spin_once(listener, timeout_sec=0.05)
            if seen[0] != last:
                last, quiet_since = seen[0], time.monotonic()
    finally:
        node.send_signal(signal.SIGINT)
        try:
            log, _ = node.communicate(timeout=30)
        except subprocess.TimeoutExpired:
            node.kill()
            log, _ = node.communicate()
        listener.destroy_node()
        rclpy.shutdown()
    new = sorted(set(out_dir.iterdir()) - before)
    recorded = new[-1] if new else None
    print(f"outputs received by the demo: {seen[0]} of {n_in} input samples")
    for ev in events:
        vals = {kv.key: float(kv.value) for kv in ev.values}
        print("start-up event summary (model time, this model vs the paper's Table 2):")
        for k in ("theta01_dot_max_rpm", "theta01_dot_min_rpm", "theta01_dot_pp_rpm", "t_max_s"):
            print(f"  {k:22s} {vals[k]:9.3f}   paper: {TABLE2['experiment'][k]:g} (experiment), "
                  f"{TABLE2['paper_model'][k]:g} (model)")
        for k in ("rattle_23_pct", "rattle_34_pct"):
            print(f"  {k:22s} {vals[k]:9.3f}")
    if not events:
        print("no start-up event was reported")
    if recorded is not None:
        info = bag_summary(recorded)
        print(f"recorded bag: {recorded} ({info['messages']} messages, "
              f"{len(info['topics'])} topics); open {recorded.name}_0.mcap in Foxglove or PlotJuggler")
    if node.returncode not in (0, -signal.SIGINT):
        print(log)
        raise RuntimeError(f"the node exited with {node.returncode}")
    return {"events": len(events), "received": seen[0], "bag": str(recorded)}
