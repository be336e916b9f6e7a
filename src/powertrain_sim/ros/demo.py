"""The main job on the bundled default: the node and a replay of bags/startup_demo talking
over real DDS, the outputs recorded, both stopped cleanly, the event summary printed."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import threading
import time
from collections import Counter
from pathlib import Path

import rclpy
from diagnostic_msgs.msg import DiagnosticStatus
from std_msgs.msg import Float64

from .. import interrupt
from ..bag import bag_summary
from ..paper import TABLE2
from ..resources import bundled_bag
from ..signals.events import StartupEvent
from . import runtime
from .node import EVENTS_QOS

#: the start-up event's figures the demo prints (the first four beside the paper's Table 2)
SUMMARY_KEYS = ("theta01_dot_max_rpm", "theta01_dot_min_rpm", "theta01_dot_pp_rpm", "t_max_s",
                "rattle_23_pct", "rattle_34_pct")

#: how long the node gets to say it is ready, to be matched over DDS after that, and to
#: finalise its recording after SIGINT (s)
START_TIMEOUT_S = 900.0
MATCH_TIMEOUT_S = 60.0
STOP_TIMEOUT_S = 60.0
_CLOSED = re.compile(r"recording closed: (.+)$")


class DemoError(RuntimeError):
    """The demo could not finish: the message says why, with the node's log when it failed."""


class _Proc:
    """A child ``powertrain-sim`` process whose output is collected on a thread (a full
    pipe would block it)."""

    def __init__(self, *args: str) -> None:
        env = {**os.environ}
        env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
        self.popen = subprocess.Popen([sys.executable, "-m", "powertrain_sim", *args], env=env,
                                      stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        self.lines: list[str] = []
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        assert self.popen.stdout is not None
        for line in self.popen.stdout:
            self.lines.append(line.rstrip("\n"))

    def finish(self, timeout: float) -> int:
        """Wait for the exit (killed after ``timeout``); the exit status."""
        try:
            self.popen.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.popen.kill()
            self.popen.wait()
        self._reader.join(timeout=5.0)
        return self.popen.returncode

    @property
    def log(self) -> str:
        return "\n".join(self.lines)


def _spin(node, seconds: float) -> None:
    rclpy.spin_once(node, timeout_sec=seconds)


def run_demo(out_dir: Path, rate: float = 1.0, bag: Path | None = None) -> dict:
    """Node + replay over DDS + recording; the event summary and the finished bag.

    The recording is read only after the node has exited 0 and said where it closed it; a
    node that fails ends the demo with its log and exit status (``DemoError``)."""
    bag = Path(bag) if bag is not None else bundled_bag("startup_demo")
    n_in = bag_summary(bag)["messages"]
    out_dir.mkdir(parents=True, exist_ok=True)
    runtime.init()
    listener = rclpy.create_node("powertrain_demo")
    events: list[DiagnosticStatus] = []
    seen = [0]
    subs = [listener.create_subscription(DiagnosticStatus, "driveline/events", events.append,
                                         EVENTS_QOS),
            listener.create_subscription(Float64, "driveline/metrics/theta01_dot_pp",
                                         lambda _m: seen.__setitem__(0, seen[0] + 1), 1000)]
    # simulated time from the replay's /clock: the recording logs the input at its arrival
    # (node clock) and the outputs at their sample stamps, one time base only with the bag's
    node = _Proc("node", "--ros-args", "-p", f"record_dir:={out_dir}", "-p", "use_sim_time:=true")
    replay: _Proc | None = None
    try:
        # the node says when it is ready: a first run on a fresh machine compiles the
        # kernels first (~10 s; minutes on a loaded machine), so wait for its word, not a
        # timer, while it lives
        told = False
        end = time.monotonic() + START_TIMEOUT_S
        while (not any("ready:" in line for line in node.lines) and node.popen.poll() is None
               and time.monotonic() < end and not interrupt.requested()):
            _spin(listener, 0.05)
            if not told and time.monotonic() > end - START_TIMEOUT_S + 5.0:
                print("waiting for the node: compiling its kernels (the first run on a machine)",
                      flush=True)
                told = True
        # then match our subscriptions to it before replaying, or the first outputs are missed
        end = time.monotonic() + MATCH_TIMEOUT_S
        while (any(s.get_publisher_count() == 0 for s in subs) and node.popen.poll() is None
               and time.monotonic() < end and not interrupt.requested()):
            _spin(listener, 0.05)
        matched = all(s.get_publisher_count() for s in subs)
        if node.popen.poll() is None and not interrupt.requested() and matched:
            print(f"node driveline_estimator started (pid {node.popen.pid}); replaying {bag} at {rate:g}x")
            replay = _Proc("replay", str(bag), "--rate", str(rate), "--clock",
                           "--wait-for-subscribers", "30")
            while replay.popen.poll() is None and not interrupt.requested():
                _spin(listener, 0.05)
            replay.finish(STOP_TIMEOUT_S)
            print(replay.log.strip())
            quiet_since = time.monotonic()
            last = seen[0]
            while (seen[0] < n_in and time.monotonic() - quiet_since < 3.0
                   and node.popen.poll() is None and not interrupt.requested()):
                _spin(listener, 0.05)
                if seen[0] != last:
                    last, quiet_since = seen[0], time.monotonic()
    finally:
        if node.popen.poll() is None:
            node.popen.send_signal(signal.SIGINT)
        status = node.finish(STOP_TIMEOUT_S)
        if replay is not None and replay.popen.poll() is None:
            replay.popen.send_signal(signal.SIGINT)
            replay.finish(STOP_TIMEOUT_S)
        for sub in subs:
            listener.destroy_subscription(sub)
        listener.destroy_node()
        runtime.shutdown()
    closed = [m.group(1).strip() for line in node.lines if (m := _CLOSED.search(line))]
    if replay is None and not interrupt.requested() and status == 0:
        raise DemoError(f"the node did not come up (ready and matched over DDS) in time; its "
                        f"log:\n{node.log}")
    if status != 0 or not closed:
        detail = f"exit status {status}" + ("" if closed else ", no 'recording closed' line")
        raise DemoError(f"the node failed ({detail}); its log:\n{node.log}\n"
                        f"a recording it left unfinished can be repaired with "
                        f"`powertrain-sim bag recover BAG`")
    interrupt.check()
    recorded = Path(closed[-1])
    print(f"outputs received by the demo: {seen[0]} of {n_in} input samples")
    if seen[0] < n_in:
        print(f"note: {n_in - seen[0]} outputs did not reach the demo (best-effort DDS under load); "
              f"the recording holds what the node received")
    # the start-up events' figures; the other events (rattle episodes, shut-downs) carry
    # strings too (dominant_order) and are only counted
    startups = [ev for ev in events if ev.name.endswith(f": {StartupEvent.kind}")]
    others = Counter(ev.name.rsplit(": ", 1)[-1] for ev in events if ev not in startups)
    for ev in startups:
        vals = {kv.key: float(kv.value) for kv in ev.values if kv.key in SUMMARY_KEYS}
        print("start-up event summary (model time, this model vs the paper's Table 2):")
        for k in SUMMARY_KEYS[:4]:
            print(f"  {k:22s} {vals[k]:9.3f}   paper: {TABLE2['experiment'][k]:g} (experiment), "
                  f"{TABLE2['paper_model'][k]:g} (model)")
        for k in SUMMARY_KEYS[4:]:
            print(f"  {k:22s} {vals[k]:9.3f}")
    if not startups:
        print("no start-up event was reported")
    if others:
        print("other events: " + ", ".join(f"{n} {kind}" for kind, n in sorted(others.items())))
    info = bag_summary(recorded)
    counts = {t["topic"]: t["count"] for t in info["topics"]}
    n_rec = counts.get("/flywheel/joint_states", 0)
    print(f"recorded bag: {recorded} ({info['messages']} messages, "
          f"{len(info['topics'])} topics); open {recorded.name}_0.mcap in Foxglove or PlotJuggler")
    if n_rec < n_in:
        print(f"note: the node received {n_rec} of {n_in} input samples (best-effort DDS under load)")
    return {"events": len(events), "startups": len(startups), "received": seen[0],
            "recorded_input": n_rec, "bag": str(recorded)}
