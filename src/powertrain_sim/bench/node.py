"""Benchmark of the live node over real DDS: latency, sustained rate without drops, CPU.

Spawns the node, publishes JointState samples stamped with the wall clock (CLOCK_REALTIME,
the node's clock) at a fixed rate from another process, and measures on
``driveline/clutch``: latency = arrival wall time - output stamp (which is the input
stamp), and the node's own count of accepted samples (``/diagnostics``) against the sent
count (drops), and whether it keeps up (``REAL_TIME_P99_MS``). ``stamp_to_publish_*`` are
the node's own figures (``/diagnostics``: input stamp -> its publish call returned) over the
1 kHz run, which lasts the node's latency window for that. CPU is the node process's user +
system time while the stream lasts.
"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from typing import Any

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.qos import QoSProfile
from sensor_msgs.msg import JointState

from ..live.session import LATENCY_WINDOW
from ..ros import runtime
from ..ros.direct import DirectSubscription
from . import NODE_INPUTS as INPUTS
from .host import machine_cpu, paced_loop_floor, steal_percent

#: A rate is sustained in real time when, besides no drops, the latency p99 stays below this:
#: the node keeps up instead of working through a growing queue (which costs no drops at
#: first, thanks to the input queue of 1000).
REAL_TIME_P99_MS = 20.0
NO_RECORDING = "''"  # record_dir:='' (an empty string parameter)
DURATION_S = 4.0  # seconds of each rate's stream


def _cpu_s(pid: int) -> float:
    with open(f"/proc/{pid}/stat") as fh:
        fields = fh.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _children_cpu_s(pid: int) -> float:
    """The running children's CPU time (the node's Foxglove server process)."""
    try:
        with open(f"/proc/{pid}/task/{pid}/children") as fh:
            kids = [int(k) for k in fh.read().split()]
    except OSError:
        return 0.0
    total = 0.0
    for kid in kids:
        with contextlib.suppress(OSError):  # it may have ended
            total += _cpu_s(kid)
    return total


PUBLISHER = """
import sys, time, numpy as np, rclpy
from rclpy.qos import QoSProfile, qos_profile_sensor_data
from sensor_msgs.msg import JointState
from powertrain_sim.bag.cdr import JointStateLayout
rate, n, kind, with_hub = float(sys.argv[1]), int(sys.argv[2]), sys.argv[3], sys.argv[4:] == ["hub"]
i = np.arange(n)
if kind == "engine":
    t = i / rate
    speed = 80.0 + 4.0 * np.sin(2 * np.pi * 25.0 * t) + 1.0 * np.sin(2 * np.pi * 50.0 * t)
    if with_hub:
        from powertrain_sim.estimator import Estimator
        from powertrain_sim.models import frame as F
        from powertrain_sim.params import load_params
        hub_speed = Estimator(load_params(None)).push(t, speed).frames[:, F.OMEGA1]
        hub_speed = hub_speed + 0.7 * np.random.default_rng(0).standard_normal(n)
else:
    speed = 80.0 + i % 50
    hub_speed = speed - 0.5 * (i % 7)
lay = JointStateLayout.build(("flywheel",))
hub_lay = JointStateLayout.build(("clutch_hub_joint",))
def encode(stamp_ns, speed, layout=lay):
    return layout.encode(np.array([stamp_ns]), np.zeros((1, 1)), np.array([[speed]]), np.zeros((1, 1)))[0]
encode(0, 0.0)  # load the compiled encoder now: its first call takes ~0.3 s
speed, hub_speed = speed.tolist(), hub_speed.tolist() if with_hub else None
rclpy.init()
node = rclpy.create_node("powertrain_bench_publisher")
qos = QoSProfile(depth=10)
qos.reliability = qos_profile_sensor_data.reliability
pub = node.create_publisher(JointState, "flywheel/joint_states", qos)
hub = node.create_publisher(JointState, "clutch_hub/joint_states", qos) if with_hub else None
while pub.get_subscription_count() == 0 or (hub is not None and hub.get_subscription_count() == 0):
    rclpy.spin_once(node, timeout_sec=0.05)
time.sleep(1.0)
period, t_next = 1.0 / rate, time.perf_counter()
for i in range(n):
    delay = t_next - time.perf_counter()
    if delay > 0:
        time.sleep(delay)
    stamp = time.time_ns()
    if hub is not None:  # both pickups read at one instant; the hub's message goes first
        hub.publish(encode(stamp, hub_speed[i], hub_lay))
    pub.publish(encode(stamp, speed[i]))
    t_next += period
print(n, flush=True)
"""


RELAY = """
import sys, time, numpy as np, rclpy
from collections import deque
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.clock import Clock, ClockType
from rclpy.qos import QoSProfile, qos_profile_sensor_data
from sensor_msgs.msg import JointState
rclpy.init()
node = rclpy.create_node("bench_relay")
out = node.create_publisher(JointState, "driveline/clutch", 10)
diag = node.create_publisher(DiagnosticArray, "/diagnostics", 10)
lat, n = deque(maxlen=int(sys.argv[2])), [0]
def relay(raw):  # the input bytes, unchanged, as the output
    out.publish(raw)
    n[0] += 1
    sec, nsec = int.from_bytes(raw[4:8], "little", signed=True), int.from_bytes(raw[8:12], "little")
    lat.append((time.time_ns() - sec * 10**9 - nsec) * 1e-9)
def report():
    vals = {"input_accepted": str(n[0])}
    if lat:
        p50, p99 = np.percentile(np.array(list(lat)), [50, 99]) * 1e3
        vals.update(stamp_to_publish_p50_ms=str(p50), stamp_to_publish_p99_ms=str(p99))
    st = DiagnosticStatus(name="bench_relay: estimator",
                          values=[KeyValue(key=k, value=v) for k, v in vals.items()])
    diag.publish(DiagnosticArray(status=[st]))
qos = QoSProfile(depth=1000)
qos.reliability = qos_profile_sensor_data.reliability
node.create_timer(1.0, report, clock=Clock(clock_type=ClockType.STEADY_TIME))
try:
    if sys.argv[1] == "direct":  # served as the node serves its input
        from powertrain_sim.ros.direct import DirectSubscription, spin_beside
        spin_beside(node, DirectSubscription(node, JointState, "flywheel/joint_states", relay, qos))
    else:  # by rclpy's executor
        node.create_subscription(JointState, "flywheel/joint_states", relay, qos, raw=True)
        rclpy.spin(node)
except KeyboardInterrupt:
    pass
"""


#: a Foxglove viewer (another process): subscribes to every channel the node serves and
#: reads everything until SIGINT, then prints how many messages it got
FOXGLOVE_CLIENT = """
import json, signal, sys, time
from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect
stop, n = [False], [0]
signal.signal(signal.SIGINT, lambda *_: stop.__setitem__(0, True))
for _ in range(600):
    try:
        ws = connect("ws://127.0.0.1:" + sys.argv[1], open_timeout=5,
                     subprotocols=["foxglove.sdk.v1", "foxglove.websocket.v1"])
        break
    except OSError:
        time.sleep(0.1)
with ws:
    while not stop[0]:
        try:
            msg = ws.recv(timeout=0.2)
        except TimeoutError:
            continue
        except ConnectionClosed:  # the node stopped first
            break
        if isinstance(msg, bytes):
            n[0] += 1
        elif (doc := json.loads(msg))["op"] == "advertise":
            ws.send(json.dumps({"op": "subscribe", "subscriptions": [
                {"id": c["id"], "channelId": c["id"]} for c in doc["channels"]]}))
print(n[0], flush=True)
"""


def _run_rate(node: Any, rate: float, seconds: float, lat: list, accepted: list,
              pid: int, hub: bool = False, kind: str = INPUTS[0]) -> dict:
    n = int(rate * seconds)
    spin_for(node, 0.5)
    start_acc = accepted[-1] if accepted else 0
    lat.clear()
    proc = subprocess.Popen([sys.executable, "-c", PUBLISHER, str(rate), str(n), kind,
                             *(("hub",) if hub else ())], stdout=subprocess.PIPE, text=True)
    first = None  # (node CPU s, its children's, wall s) at the first output: CPU counts while streaming
    machine = None
    while proc.poll() is None:
        rclpy.spin_once(node, timeout_sec=0.05)
        if first is None and lat:
            first = (_cpu_s(pid), _children_cpu_s(pid), time.monotonic())
            machine = machine_cpu()
    cpu = kids = steal = None
    if first is not None:
        wall = time.monotonic() - first[2]
        cpu = (_cpu_s(pid) - first[0]) / wall * 100
        kids = (_children_cpu_s(pid) - first[1]) / wall * 100
        steal = steal_percent(machine, machine_cpu())
    if proc.returncode != 0:
        raise RuntimeError(f"the benchmark publisher failed with {proc.returncode}")
    spin_for(node, 2.0)
    got = (accepted[-1] if accepted else 0) - start_acc
    arr = np.array(lat) * 1e3
    return {"rate_hz": rate, "sent": n, "accepted_by_node": got, "drops": n - got,
            "cpu_percent_of_one_core": cpu, "children_cpu_percent_of_one_core": kids,
            "machine_steal_percent": steal,
            "latency_p50_ms": float(np.percentile(arr, 50)) if arr.size else None,
            "latency_p99_ms": float(np.percentile(arr, 99)) if arr.size else None}


def spin_for(node: Any, seconds: float) -> None:
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.02)


def run_node_bench(rates: tuple[float, ...] = (1000.0, 2000.0, 3000.0, 4000.0, 5000.0),
                   seconds: float = DURATION_S, batch_period_s: float = 0.0, record: bool = False,
                   baseline: bool = False, foxglove: bool = False,
                   orders: str = "on", observer: bool = False,
                   input_kind: str = INPUTS[0]) -> dict[str, Any]:
    """The node's figures; with ``baseline`` also those of a bare relay (``RELAY``) measured
    the same way right after: served as the node serves its input (the floor that rclpy and
    this machine set), and dispatched by rclpy's executor (what that costs), then the
    machine's own tail (``paced_loop_floor``). ``orders``:
    "on" (the node's default order tracking), "off" (orders_rate_hz 0), or "both": on, then
    the same rates again with it off (``without_orders``) and the p99 difference at 1 kHz.
    With ``foxglove``, then the node again with its Foxglove server on and one client
    (``FOXGLOVE_CLIENT``, another process) subscribed to everything. With ``observer``,
    then the node in observer mode (``estimator_mode`` observer) at 1 kHz only, a hub
    publisher beside the flywheel's (same stamps, its message first), ``driveline/uncertainty``
    subscribed by the probe too. ``input_kind``: the publisher's speeds (``INPUTS``)."""
    if input_kind not in INPUTS:
        raise ValueError(f"input_kind must be one of {INPUTS}, got {input_kind!r}")
    os.environ.setdefault("ROS_DOMAIN_ID", str(150 + os.getpid() % 80))
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")

    def node(tmp: str, *extra: str, with_orders: bool = orders != "off") -> list[str]:
        return [sys.executable, "-m", "powertrain_sim", "node", "--ros-args",
                "-p", f"record_dir:={tmp if record else NO_RECORDING}",
                "-p", f"batch_period_s:={batch_period_s}", "-p", "diagnostics_period_s:=1.0",
                *(() if with_orders else ("-p", "orders_rate_hz:=0.0")), *extra]

    with tempfile.TemporaryDirectory(prefix="powertrain_bench_") as tmp:
        result = _measure(node(tmp), rates, seconds, kind=input_kind)
        if orders == "both":
            off = _measure(node(tmp, with_orders=False), rates, seconds, kind=input_kind)
            result["without_orders"] = {k: v for k, v in off.items() if k != "note"}
            on99, off99 = (r.get("stamp_to_publish_p99_ms_at_1kHz") for r in (result, off))
            if on99 is not None and off99 is not None:
                result["orders_cost_stamp_to_publish_p99_ms"] = on99 - off99
    result.update(batch_period_s=batch_period_s, recording=record, order_tracking=orders,
                  input=input_kind)
    if foxglove:
        port = _free_port()
        client = subprocess.Popen([sys.executable, "-c", FOXGLOVE_CLIENT, str(port)],
                                  stdout=subprocess.PIPE, text=True)
        try:
            with tempfile.TemporaryDirectory(prefix="powertrain_bench_") as tmp:
                fox = _measure(node(tmp, "-p", f"foxglove_port:={port}"), rates, seconds,
                               kind=input_kind)
        finally:
            client.send_signal(signal.SIGINT)
            got = client.communicate(timeout=30)[0].strip()
        fox["client_messages_received"] = int(got) if got.isdigit() else None
        key = "stamp_to_publish_p99_ms_at_1kHz"
        if fox[key] is not None and result[key] is not None:
            fox["stamp_to_publish_p99_ms_at_1kHz_minus_without"] = fox[key] - result[key]
        fox["tap_ns_per_message"] = _tap_cost_ns()
        result["with_foxglove_client"] = fox
    if observer:
        with tempfile.TemporaryDirectory(prefix="powertrain_bench_") as tmp:
            obs = _measure(node(tmp, "-p", "estimator_mode:=observer"), (1000.0,), seconds,
                           hub=True, kind=input_kind)
        obs["rates_hz"] = [1000.0]
        result["observer"] = obs
    if baseline:
        for key, how in (("relay_baseline", "direct"), ("relay_by_executor", "executor")):
            relay = _measure([sys.executable, "-c", RELAY, how, str(LATENCY_WINDOW)], (1000.0,),
                             seconds, kind=input_kind)
            result[key] = {k: v for k, v in relay.items() if k.endswith("_at_1kHz")}
        result["paced_loop_floor"] = paced_loop_floor()
    return result


def _tap_cost_ns(n: int = 5000, repeats: int = 7) -> dict[str, float]:
    """What the Foxglove tap costs the input path per message (best of ``repeats``), with
    no subscriber to the topic and with one (the sender draining beside it)."""
    from ..live.foxglove import FoxgloveBridge, FoxgloveSpec

    topic, data = "/driveline/clutch", bytes(48)
    bridge = FoxgloveBridge(FoxgloveSpec(0), [(topic, "sensor_msgs/msg/JointState")])
    out = {}
    try:
        for key, active in (("no_subscriber", frozenset()), ("subscribed", frozenset([topic]))):
            best = float("inf")
            for _ in range(repeats):
                bridge._active = active  # as the sender sets it for a subscribed channel
                t0 = time.perf_counter_ns()
                for i in range(n):
                    bridge.tap(topic, "", i, data)
                best = min(best, (time.perf_counter_ns() - t0) / n)
                time.sleep(0.1)  # drained
            out[key] = best
    finally:
        bridge.close()
    return out


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _measure(command: list[str], rates: tuple[float, ...], seconds: float,
             hub: bool = False, kind: str = INPUTS[0]) -> dict[str, Any]:
    proc = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    runtime.init()
    node = rclpy.create_node("powertrain_bench")
    lat: list[float] = []
    accepted: list[int] = []
    node_side: dict[str, float] = {}

    def on_out(raw: bytes) -> None:
        now = time.time_ns()
        sec, nsec = np.frombuffer(raw[4:12], dtype="<i4")[0], np.frombuffer(raw[8:12], "<u4")[0]
        lat.append((now - (int(sec) * 1_000_000_000 + int(nsec))) * 1e-9)

    def on_diag(msg: DiagnosticArray) -> None:
        for st in msg.status:
            if st.name.endswith("estimator"):
                vals = {kv.key: kv.value for kv in st.values}
                accepted.append(int(vals["input_accepted"]))
                node_side.update({k: float(v) for k, v in vals.items()
                                  if k.startswith(("stamp_to", "observer_samples"))})

    # the probe takes the outputs as the node takes its input: rclpy's executor would cost
    # it ~25 % of a core, taken from the cores the node runs on
    probe = DirectSubscription(node, JointState, "driveline/clutch", on_out, QoSProfile(depth=10000))
    probing = threading.Thread(target=probe.spin, daemon=True)
    probing.start()
    unc: list[int] = [0]  # observer mode: driveline/uncertainty messages received
    probes = [(probe, probing)]
    if hub:  # taken the same way, on a thread of its own
        unc_probe = DirectSubscription(node, JointState, "driveline/uncertainty",
                                       lambda _m: unc.__setitem__(0, unc[0] + 1),
                                       QoSProfile(depth=10000))
        probes.append((unc_probe, threading.Thread(target=unc_probe.spin, daemon=True)))
        probes[-1][1].start()
    node.create_subscription(DiagnosticArray, "/diagnostics", on_diag, 10)
    try:
        end = time.monotonic() + 120  # ~40 s on the 2-core VM when it is loaded
        while not accepted:
            rclpy.spin_once(node, timeout_sec=0.1)
            if time.monotonic() > end:
                raise RuntimeError("the node did not come up within 120 s")
        _run_rate(node, 1000.0, 1.0, lat, accepted, proc.pid, hub, kind)  # warm-up, discarded
        results = []
        for rate in rates:
            # at 1 kHz as long as the node's latency window, so that it holds this run alone
            run_s = max(seconds, LATENCY_WINDOW / rate) if rate == 1000.0 else seconds
            before = unc[0]
            results.append(_run_rate(node, rate, run_s, lat, accepted, proc.pid, hub, kind))
            if hub:
                results[-1]["uncertainty_received"] = unc[0] - before
            results[-1].update({f"node_{k}": v for k, v in node_side.items()})
    finally:
        for sub, thread in probes:
            sub.stop()
            thread.join()
            sub.destroy()
        node.destroy_node()
        runtime.shutdown()
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=30)
    no_drop = [r["rate_hz"] for r in results if r["drops"] == 0]
    # keeping up, not just queueing: no drops and a backlog that stays under REAL_TIME_P99_MS
    real_time = [r["rate_hz"] for r in results if r["drops"] == 0
                 and r["latency_p99_ms"] is not None and r["latency_p99_ms"] < REAL_TIME_P99_MS]
    at_1k = next((r for r in results if r["rate_hz"] == 1000.0), results[0])
    return {
        "stamp_to_publish_p50_ms_at_1kHz": at_1k.get("node_stamp_to_publish_p50_ms"),
        "stamp_to_publish_p99_ms_at_1kHz": at_1k.get("node_stamp_to_publish_p99_ms"),
        "latency_p50_ms_at_1kHz": at_1k["latency_p50_ms"],
        "latency_p99_ms_at_1kHz": at_1k["latency_p99_ms"],
        "max_rate_without_drops_hz": max(no_drop) if no_drop else 0.0,
        "max_rate_in_real_time_hz": max(real_time) if real_time else 0.0,
        "cpu_percent_of_one_core_at_1kHz": at_1k["cpu_percent_of_one_core"],
        # the Foxglove server's own process, beside the node's figure
        "children_cpu_percent_of_one_core_at_1kHz": at_1k["children_cpu_percent_of_one_core"],
        # the hypervisor's share of the machine's CPU time during the stream: where it is
        # high, the tail is the VM's, not the node's
        "machine_steal_percent_at_1kHz": at_1k["machine_steal_percent"],
        "runs": results,
        "note": "the node, a publisher process and this probe share the 2-core VM; cpu is "
                "the node's from its first output to the publisher's exit (its children's, "
                "the Foxglove server process, apart)",
    }
