"""The Foxglove WebSocket server (live/foxglove.py) over real sockets, with a real client
(``websockets`` speaking the Foxglove protocol); then in the node over real DDS."""

from __future__ import annotations

import json
import math
import os
import re
import signal
import socket
import struct
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

pytest.importorskip("foxglove")
pytest.importorskip("websockets")

import contextlib

from powertrain_sim.bag.schemas import schema_text
from powertrain_sim.live.foxglove import FoxgloveBridge, FoxgloveError, FoxgloveSpec

from . import fox
from .conftest import ROOT

TOPICS = [("/flywheel/joint_states", "sensor_msgs/msg/JointState"),
          ("/driveline/metrics/rattle_34", "std_msgs/msg/Float64"),
          ("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray")]
F64 = "/driveline/metrics/rattle_34"


def _f64(x: float) -> bytes:
    return b"\x00\x01\x00\x00" + struct.pack("<d", x)


@pytest.fixture
def bridge():
    b = FoxgloveBridge(FoxgloveSpec(0), TOPICS)  # port 0: the system picks a free one
    yield b
    b.close()


def _feed(b: FoxgloveBridge, start: int, n: int, pace: int = 20) -> None:
    for i in range(start, start + n):
        b.tap(F64, TOPICS[1][1], 1_000_000 * i, _f64(float(i)))
        if i % pace == 0:
            time.sleep(0.001)


def _values(got: list[tuple[int, bytes]]) -> list[int]:
    return [int(struct.unpack_from("<d", p, 4)[0]) for _, p in got]


def test_advertises_what_it_serves_with_schemas_and_sends_cdr(bridge) -> None:
    c = fox.Client(bridge.port)
    try:
        assert c.info["capabilities"] == []  # no publishing, parameters, services
        assert bridge.spec.host == "127.0.0.1"
        assert {t: (ch["schemaName"], ch["encoding"], ch["schemaEncoding"]) for t, ch in c.channels.items()} \
            == {t: (typ, "cdr", "ros2msg") for t, typ in TOPICS}
        for t, typ in TOPICS:
            assert c.channels[t]["schema"] == schema_text(typ)
        c.subscribe(F64)
        # the first messages wait for the sender to see the subscription (ACTIVE_POLL_S)
        assert c.pump_until(lambda: bool(bridge._active), 10)
        _feed(bridge, 0, 500)
        assert c.pump_until(lambda: len(c.received(F64)) >= 500, 10)
        got = c.received(F64)
        assert _values(got) == list(range(500))
        assert [t for t, _ in got] == [1_000_000 * i for i in range(500)]  # log time = stamp
        assert not c.received("/diagnostics")  # only what was subscribed to
    finally:
        c.close()


def test_unsubscribed_topics_cost_one_lookup(bridge) -> None:
    _feed(bridge, 0, 1000)
    assert not bridge._queue and bridge.dropped == 0


def test_refuses_publishing_parameters_and_services(bridge) -> None:
    c = fox.Client(bridge.port)
    try:
        c.send({"op": "advertise", "channels": [{"id": 1, "topic": "/flywheel/joint_states",
                                                 "encoding": "cdr", "schemaName": TOPICS[0][1]}]})
        c.send(b"\x01" + struct.pack("<I", 1) + _f64(1.0))  # client message data
        c.send({"op": "getParameters", "parameterNames": [], "id": "a"})
        c.send({"op": "setParameters", "parameters": [{"name": "pp_warn_rpm", "value": 1.0}], "id": "b"})
        c.send({"op": "subscribeParameterUpdates", "parameterNames": ["pp_warn_rpm"]})
        c.send(b"\x02" + struct.pack("<III", 1, 1, 4) + b"cdr!")  # service call request
        c.pump_until(lambda: len(c.statuses) >= 4, 10)
        text = " ".join(s["message"] for s in c.statuses)
        assert "does not support clientPublish" in text and "does not support parameters" in text
        assert all(s["level"] == 2 for s in c.statuses)  # errors
        # nothing a client sent reached the served topics
        c.subscribe()
        c.pump(0.5)
        assert not c.data
    finally:
        c.close()


def _raw_socket_garbage(port: int) -> None:
    with socket.create_connection(("127.0.0.1", port)) as s:
        s.sendall(b"\x00\xff GARBAGE \r\n\r\n" * 100)
        s.settimeout(5)
        with contextlib.suppress(OSError):
            s.recv(100)


def test_hostile_clients_cost_only_their_connection(bridge, caplog) -> None:
    """Garbage (not HTTP, bad frames, bad JSON), a flood of subscribe requests and a client
    that subscribes to everything and never reads: a well-behaved client beside them gets
    every message, in order, and the bridge drops nothing."""
    good = fox.Client(bridge.port)
    good.subscribe(F64)
    # never reads: websockets stops reading its socket once max_queue messages wait
    sleeper = fox.Client(bridge.port, max_queue=1)
    sleeper.subscribe()
    assert good.pump_until(lambda: F64 in bridge._active, 10)
    stop = threading.Event()
    fed = [0]

    def feed() -> None:
        while not stop.is_set():
            _feed(bridge, fed[0], 200)
            fed[0] += 200

    def read() -> None:  # the good client reads all along
        while not stop.is_set():
            good.pump(0.05)

    feeder, reader = threading.Thread(target=feed), threading.Thread(target=read)
    feeder.start()
    reader.start()
    hostile = []
    try:
        _raw_socket_garbage(bridge.port)
        bad = fox.Client(bridge.port)
        hostile.append(bad)
        for junk in ("{", "null", '{"op": 5}', '{"op": "subscribe", "subscriptions": "x"}',
                     json.dumps({"op": "subscribe", "subscriptions": [{"id": -1, "channelId": 2**40}]}),
                     b"", b"\x01", b"\xff" * 1000, b"\x02\x00"):
            try:
                bad.send(junk)
            except Exception:  # the server may have closed this connection: its right
                break
        flood = fox.Client(bridge.port)
        hostile.append(flood)
        ids = [ch["id"] for ch in flood.channels.values()]
        try:
            for k in range(300):
                subs = [{"id": k * 500 + j, "channelId": ids[j % len(ids)]} for j in range(500)]
                flood.send({"op": "subscribe", "subscriptions": subs})
                flood.send({"op": "unsubscribe", "subscriptionIds": [s["id"] for s in subs]})
        except Exception:
            pass  # disconnected for it: fine
    finally:
        stop.set()
        feeder.join()
        reader.join()
    n = fed[0]
    assert good.pump_until(lambda: len(good.received(F64)) >= n, 30), (len(good.received(F64)), n)
    assert _values(good.received(F64)) == list(range(n))
    assert bridge.dropped == 0 and bridge.errors == 0
    assert not [r for r in caplog.records if r.name.startswith("foxglove")]  # no line per bad frame
    # and the server still takes new clients
    late = fox.Client(bridge.port)
    assert set(late.channels) == {t for t, _ in TOPICS}
    for c in (late, good, sleeper, *hostile):
        with contextlib.suppress(Exception):
            c.close()


def test_port_taken_is_one_clear_error() -> None:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        with pytest.raises(FoxgloveError, match=r"cannot listen on 127\.0\.0\.1"):
            FoxgloveBridge(FoxgloveSpec(s.getsockname()[1]), TOPICS)


def test_close_joins_the_sender_and_stops_the_server(bridge) -> None:
    port = bridge.port
    bridge.close()
    assert not bridge._thread.is_alive()

    def refused() -> bool:  # the server process closes its listener soon after its stdin's EOF
        if fox.refused(port):
            return True
        time.sleep(0.1)
        return False

    assert any(refused() for _ in range(100))
    bridge.close = lambda: None  # the fixture's


def test_the_server_process_yields_the_cpu_and_a_dead_one_costs_nothing(bridge) -> None:
    """The server's own process runs NICE below the node; killed, the bridge says so in its
    report, stops enqueueing (the tap is one look-up again) and still closes cleanly."""
    from powertrain_sim.live.foxglove_server import NICE

    mine = os.getpriority(os.PRIO_PROCESS, 0)
    assert os.getpriority(os.PRIO_PROCESS, bridge._proc.pid) == min(19, mine + NICE)
    c = fox.Client(bridge.port)
    try:
        c.subscribe(F64)
        assert c.pump_until(lambda: F64 in bridge._active, 10)
        bridge._proc.kill()
        end = time.monotonic() + 30
        while not bridge.failure and time.monotonic() < end:
            _feed(bridge, 0, 100)
            time.sleep(0.05)
        assert "foxglove server process" in bridge.report()["foxglove_failure"]
        assert not bridge._active
        time.sleep(0.1)  # the sender's last round
        _feed(bridge, 0, 1000)
        assert not bridge._queue
    finally:
        c.close()


def test_the_server_process_ends_with_a_killed_node(tmp_path: Path) -> None:
    """SIGKILL of the process that holds the bridge: its server process sees EOF and exits
    (no orphan keeps the port)."""
    script = ("from powertrain_sim.live.foxglove import FoxgloveBridge, FoxgloveSpec\n"
              f"b = FoxgloveBridge(FoxgloveSpec(0), {TOPICS!r})\n"
              "print(b._proc.pid, b.port, flush=True)\n"
              "import time; time.sleep(600)\n")
    holder = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
    try:
        pid, port = (int(x) for x in holder.stdout.readline().split())  # type: ignore[union-attr]
        fox.Client(port).close()  # it serves
    finally:
        holder.kill()
        holder.wait()

    def gone() -> bool:
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return True
        with open(f"/proc/{pid}/stat") as fh:  # ended, not yet reaped by init: a zombie
            return fh.read().rsplit(")", 1)[1].split()[0] == "Z"

    end = time.monotonic() + 30
    while not gone() and time.monotonic() < end:
        time.sleep(0.05)
    assert gone()


def test_layout_is_a_foxglove_layout_over_served_topics() -> None:
    """config/foxglove_layout.json: the shape Foxglove's "Import layout" reads (configById,
    globalVariables, userNodes, layout tree whose leaves are the panels' ids), over topics the
    node serves and records, plotting message paths that exist in their schemas."""
    from powertrain_sim.live.session import EMITTED
    from powertrain_sim.outputs import OUTPUT_TOPICS

    doc = json.loads((ROOT / "config" / "foxglove_layout.json").read_text())
    assert set(doc) >= {"configById", "globalVariables", "userNodes", "layout"}

    def leaves(node: object) -> list[str]:
        if isinstance(node, str):
            return [node]
        assert isinstance(node, dict) and set(node) >= {"first", "second", "direction"}
        return leaves(node["first"]) + leaves(node["second"])

    assert sorted(leaves(doc["layout"])) == sorted(doc["configById"])
    TOPICS_ALL = [("/" + n, t) for n, t in OUTPUT_TOPICS] + [
        ("/" + e.topic.lstrip("/"), e.type) for e in EMITTED] + [
        ("/flywheel/joint_states", "sensor_msgs/msg/JointState")]
    assert "/driveline/orders" in dict(TOPICS_ALL)
    served = {t for t, _ in TOPICS_ALL}
    scripts = {}  # a user script's output topic -> the fields it returns
    for node in doc["userNodes"].values():
        src = node["sourceCode"]
        inputs = re.search(r"export const inputs = \[([^]]*)\]", src)
        output = re.search(r'export const output = "([^"]+)"', src)
        assert inputs and output, src
        assert inputs.group(1).strip('"') in served
        out = output.group(1)
        scripts[out] = set(re.findall(r"(\w+): number", src))
    paths = [s["value"] for k, cfg in doc["configById"].items() if k.startswith("Plot!")
             for s in cfg["paths"]]
    assert paths
    for p in paths:
        topic, field = p.split(".", 1)
        if topic in scripts:
            assert field in scripts[topic], p
            continue
        assert topic in served, p
        # the field exists in the topic's message definition
        typ = dict(TOPICS_ALL)[topic]
        assert re.search(rf"^\S+ {field.split('[')[0]}$", schema_text(typ), re.M), p
    kinds = {k.split("!")[0] for k in doc["configById"]}
    assert kinds == {"Plot", "RawMessages", "DiagnosticSummary"}
    raw = [cfg["topicPath"] for k, cfg in doc["configById"].items() if k.startswith("RawMessages!")]
    assert raw == ["/driveline/events"]


# --- in the node, over DDS ----------------------------------------------------------------

DEMO = ROOT / "bags" / "startup_demo"


@pytest.fixture
def ros():
    pytest.importorskip("rclpy")
    from powertrain_sim.params import load_params
    from powertrain_sim.ros.node import compile_kernels

    from . import dds

    compile_kernels(load_params(ROOT / "config" / "truck_4dof.yaml"))
    with dds.session() as d:
        yield d


def _clutch_values(raws: list[bytes]) -> np.ndarray:
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_JAZZY)
    out: list[list[float]] = []
    for raw in raws:
        m: Any = ts.deserialize_cdr(raw, "sensor_msgs/msg/JointState")
        assert list(m.name) == ["clutch_damper"]
        out.append([m.header.stamp.sec, m.header.stamp.nanosec, *m.position, *m.velocity, *m.effort])
    return np.array(out)


@pytest.mark.dds
def test_node_serves_clutch_equal_to_its_recording(tmp_path: Path, ros) -> None:
    """Foxglove client on a running node: /driveline/clutch decoded (CDR, rosbags) equals
    the node's recording of the same messages, all of them; SIGINT ends it with exit 0."""
    from . import dds
    from .test_ros import mcap_data

    rec = tmp_path / "rec"
    port = fox.free_port()
    node = ros.spawn("node", "--ros-args", "-p", f"record_dir:={rec}", "-p", f"foxglove_port:={port}")
    log = "".join(dds.wait_for_line(node, "ready", dds.READY_S))
    c = None
    try:
        c = fox.Client(port)
        assert "/driveline/clutch" in c.channels and "/driveline/events" in c.channels
        c.subscribe("/driveline/clutch", "/diagnostics", "/flywheel/joint_states", "/driveline/events",
                    "/driveline/orders")
        c.pump(0.5)  # the sender sees the subscription (ACTIVE_POLL_S)
        done = threading.Event()
        result: list = []
        def play() -> None:
            result.append(ros.run("replay", str(DEMO), "--rate", "2", "--wait-for-subscribers", "60"))
            done.set()

        replay = threading.Thread(target=play)
        replay.start()
        c.pump_until(done.is_set, 120)
        replay.join()
        assert result[0].returncode == 0, result[0].stdout + result[0].stderr
        c.pump(1.5)  # the last messages, and a /diagnostics
    finally:
        log += dds.stop(node)
        if c is not None:
            c.close()
    assert node.returncode == 0, log[-3000:]
    assert "foxglove server on ws://127.0.0.1:" in log
    recorded = mcap_data(next(rec.iterdir()))["/driveline/clutch"]
    live = [p for _, p in c.received("/driveline/clutch")]
    # every message the node recorded also reached the client (the node's best-effort input
    # may lose a few of the replay's 4001 on a loaded machine: counted, not our subject here)
    assert len(recorded) > 3000 and len(live) == len(recorded)
    np.testing.assert_array_equal(_clutch_values(live), _clutch_values(recorded))
    # log time is the output's stamp (the input's)
    stamps = [t for t, _ in c.received("/driveline/clutch")]
    want = _clutch_values(recorded)
    assert stamps == [int(sec) * 1_000_000_000 + int(ns) for sec, ns in want[:, :2]]
    # the input as received, the events (one start-up, rattle episodes) and the order
    # tracks, under the names the recording uses
    data = mcap_data(next(rec.iterdir()))
    assert [p for _, p in c.received("/flywheel/joint_states")] == data["/flywheel/joint_states"]
    assert [p for _, p in c.received("/driveline/events")] == data["/driveline/events"]
    assert sum(b": start-up" in p for p in data["/driveline/events"]) == 1
    assert len(data["/driveline/orders"]) > 10
    assert [p for _, p in c.received("/driveline/orders")] == data["/driveline/orders"]
    diag = c.received("/diagnostics")
    assert diag and b"foxglove_dropped" in diag[-1][1]


@pytest.mark.dds
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_node_with_server_and_a_stalled_client_exits_0_on_signal(tmp_path: Path, ros, sig: int) -> None:
    """A client subscribed to everything that never reads, mid-stream: the signal still ends
    the node with exit 0 and a finalised bag."""
    from rclpy.duration import Duration
    from sensor_msgs.msg import JointState

    from powertrain_sim.bag import bag_summary

    from . import dds

    rec = tmp_path / "rec"
    port = fox.free_port()
    # a history above the burst: a reliable KEEP_LAST writer drops its oldest unacknowledged
    # sample when it is full (9 of 300 once, the node being slow beside the stalled client)
    pub = ros.node.create_publisher(JointState, "flywheel/joint_states", 1000)
    node = ros.spawn("node", "--ros-args", "-p", f"record_dir:={rec}", "-p", "input_qos:=reliable",
                     "-p", f"foxglove_port:={port}")
    log = "".join(dds.wait_for_line(node, "ready", dds.READY_S))
    stalled = fox.Client(port, max_queue=1)
    stalled.subscribe()
    try:
        assert ros.spin_until(lambda: pub.get_subscription_count() > 0, 30)
        for i in range(300):
            m = JointState(name=["flywheel"], velocity=[80.0 + 10 * math.sin(i / 20)])
            m.header.stamp.sec, m.header.stamp.nanosec = 50, i * 1_000_000
            pub.publish(m)
            time.sleep(0.001)
        # every sample acknowledged by the node's reader before the signal: the node then
        # takes what DDS holds and records it all
        assert pub.wait_for_all_acked(Duration(seconds=60))
        ros.spin_for(0.3)
    finally:
        log += dds.stop(node, sig)
        ros.node.destroy_publisher(pub)
        with contextlib.suppress(Exception):
            stalled.close()
    assert node.returncode == 0, log[-3000:]
    assert "Traceback" not in log and "recording closed" in log, log[-3000:]
    counts = {t["topic"]: t["count"] for t in bag_summary(next(rec.iterdir()))["topics"]}
    assert counts["/flywheel/joint_states"] == 300 == counts["/driveline/clutch"]


@pytest.mark.dds
def test_node_port_taken_is_one_line(ros) -> None:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        out = ros.run("node", "--ros-args", "-p", "record_dir:=''", "-p",
                      f"foxglove_port:={s.getsockname()[1]}", timeout=120)
    assert out.returncode == 2, out.stdout + out.stderr
    assert "error: foxglove server cannot listen on 127.0.0.1" in out.stdout
    assert "Traceback" not in out.stdout + out.stderr


def test_foxglove_parameters_checked() -> None:
    pytest.importorskip("rclpy")
    from rcl_interfaces.msg import ParameterType

    from powertrain_sim.ros import parameters as P

    assert P.SPECS["foxglove_port"].default == 0 and P.SPECS["foxglove_host"].default == "127.0.0.1"
    d = P.descriptor("foxglove_port", P.SPECS["foxglove_port"])
    assert d.type == ParameterType.PARAMETER_INTEGER and d.read_only
    assert d.integer_range[0].from_value == 0 and d.integer_range[0].to_value == 65535
    assert P.check("foxglove_port", 8765) is None
    assert "must be an integer" in (P.check("foxglove_port", 8765.0) or "")
    assert "must be an integer" in (P.check("foxglove_port", True) or "")
    assert "[0, 65535]" in (P.check("foxglove_port", 70000) or "")
