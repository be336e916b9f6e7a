"""Benchmark of the managed node's transitions over DDS, as a bench orchestrator sees them.

Spawns ``node --managed`` (recording on, into a temporary folder), waits for its lifecycle
services, and times each ``change_state`` call from the client: configure (kernels from
the on-disk cache, the recording's schemas loaded), then ``cycles`` activate / deactivate
pairs (a new bag each, finalised on deactivate), cleanup and shutdown. Round trips include
the DDS service request and reply on localhost.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
import rclpy
from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState
from rclpy.executors import SingleThreadedExecutor

from ..ros import runtime

DURATION_S = 5  # activate/deactivate cycles (the harness's --duration)
NODE = "/driveline_estimator"


def run_lifecycle_bench(cycles: int = DURATION_S) -> dict[str, Any]:
    """Round-trip times (ms) of each transition; activate/deactivate as median and max."""
    os.environ.setdefault("ROS_DOMAIN_ID", str(150 + os.getpid() % 80))
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    cycles = max(1, int(cycles))
    with tempfile.TemporaryDirectory(prefix="powertrain_bench_") as tmp:
        proc = subprocess.Popen([sys.executable, "-m", "powertrain_sim", "node", "--managed",
                                 "--ros-args", "-p", f"record_dir:={tmp}"],
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        runtime.init()
        node = rclpy.create_node("powertrain_bench_lifecycle")
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        client = node.create_client(ChangeState, f"{NODE}/change_state")
        try:
            if not client.wait_for_service(timeout_sec=120):
                raise RuntimeError("the managed node never offered change_state")
            # a new client's first reply can be lost (docs/node.md): a refused transition
            # first, sent again until answered, then the timed ones
            refused = ChangeState.Request(transition=Transition(id=Transition.TRANSITION_DESTROY))
            for _ in range(60):
                fut = client.call_async(refused)
                executor.spin_until_future_complete(fut, timeout_sec=5)
                if fut.done():
                    break
                client.remove_pending_request(fut)

            def call(transition: int) -> float:
                t0 = time.perf_counter()
                fut = client.call_async(ChangeState.Request(transition=Transition(id=transition)))
                executor.spin_until_future_complete(fut, timeout_sec=300)
                if not fut.done() or not fut.result().success:
                    raise RuntimeError(f"transition {transition} failed")
                return (time.perf_counter() - t0) * 1e3

            configure = call(Transition.TRANSITION_CONFIGURE)
            act, deact = [], []
            for _ in range(cycles):
                act.append(call(Transition.TRANSITION_ACTIVATE))
                deact.append(call(Transition.TRANSITION_DEACTIVATE))
            cleanup = call(Transition.TRANSITION_CLEANUP)
            shutdown = call(Transition.TRANSITION_UNCONFIGURED_SHUTDOWN)
            code = proc.wait(timeout=60)
            bags = len(list(Path(tmp).iterdir()))
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
            executor.shutdown()
            node.destroy_node()
            runtime.shutdown()
    return {"cycles": cycles, "configure_ms": round(configure, 1),
            "activate_median_ms": round(float(np.median(act)), 1), "activate_max_ms": round(max(act), 1),
            "deactivate_median_ms": round(float(np.median(deact)), 1),
            "deactivate_max_ms": round(max(deact), 1), "cleanup_ms": round(cleanup, 1),
            "shutdown_ms": round(shutdown, 1), "bags_written": bags, "exit_status": code}
