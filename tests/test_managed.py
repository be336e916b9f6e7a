"""The managed (lifecycle) node over real DDS, driven by a real lifecycle client.

Each test has a ROS domain of its own (tests/dds.py). The client is what a HIL bench's
orchestrator does: ``<node>/change_state`` and ``<node>/get_state`` (lifecycle_msgs).
"""

from __future__ import annotations

import math
import signal
import time
from pathlib import Path

import pytest

rclpy = pytest.importorskip("rclpy")
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from lifecycle_msgs.msg import State, Transition, TransitionEvent  # noqa: E402
from lifecycle_msgs.srv import ChangeState, GetState  # noqa: E402
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue  # noqa: E402
from rcl_interfaces.srv import SetParameters  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_srvs.srv import Trigger  # noqa: E402

from powertrain_sim.bag import bag_summary  # noqa: E402

from . import dds  # noqa: E402

pytestmark = pytest.mark.dds
NODE = "/driveline_estimator"
T = Transition


@pytest.fixture
def ros(compiled):
    with dds.session("lifecycle_client") as d:
        yield d


class Lifecycle:
    """A lifecycle client of the node, as a bench orchestrator has one."""

    def __init__(self, ros) -> None:
        self.ros = ros
        self.change = ros.node.create_client(ChangeState, f"{NODE}/change_state")
        self.get = ros.node.create_client(GetState, f"{NODE}/get_state")
        self.set = ros.node.create_client(SetParameters, f"{NODE}/set_parameters")
        self.events: list[TransitionEvent] = []
        self.sub = ros.node.create_subscription(TransitionEvent, f"{NODE}/transition_event",
                                                self.events.append, 10)
        for cli in (self.change, self.get, self.set):
            assert cli.wait_for_service(timeout_sec=60), cli.srv_name
        # transition events are not latched: matched before the first transition
        assert ros.spin_until(lambda: self.sub.get_publisher_count() > 0, 30)
        # Each client's first reply can be lost while the server has not matched the
        # client's response reader (tests/dds.py, Dds.call): a request that may be served
        # twice goes first on each, resent until answered, before any that must not be.
        ros.call(self.get, GetState.Request())
        ros.call(self.set, SetParameters.Request(parameters=[]))
        ros.call(self.change, ChangeState.Request(transition=Transition(id=T.TRANSITION_DESTROY)))

    def _call(self, cli, req):
        fut = cli.call_async(req)
        assert self.ros.spin_until(fut.done, 120), f"no reply from {cli.srv_name}"
        return fut.result()

    def transition(self, tid: int) -> bool:
        return self._call(self.change, ChangeState.Request(transition=Transition(id=tid))).success

    def state(self) -> str:
        return self.ros.call(self.get, GetState.Request()).current_state.label

    def set_param(self, name: str, value: str):
        pv = ParameterValue(type=ParameterType.PARAMETER_STRING, string_value=value)
        if isinstance(value, float):
            pv = ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=value)
        req = SetParameters.Request(parameters=[Parameter(name=name, value=pv)])
        return self._call(self.set, req).results[0]

    def close(self) -> None:
        for cli in (self.change, self.get, self.set):
            self.ros.node.destroy_client(cli)
        self.ros.node.destroy_subscription(self.sub)


def _js(t: float, speed: float) -> JointState:
    m = JointState()
    m.header.stamp.sec = math.floor(t)
    m.header.stamp.nanosec = round((t - math.floor(t)) * 1e9)
    m.name = ["flywheel"]
    m.velocity = [speed]
    return m


def _stream(ros, pub, t0: float, n: int) -> None:
    assert ros.spin_until(lambda: pub.get_subscription_count() > 0, 30), "input never matched"
    for i in range(n):
        pub.publish(_js(t0 + i * 1e-3, 80.0 + 10 * math.sin(i / 20)))
        time.sleep(0.0005)


def _counts(bag: Path) -> dict[str, int]:
    return {t["topic"]: t["count"] for t in bag_summary(bag)["topics"]}  # finalised, or it raises


def test_lifecycle_transitions_record_one_bag_per_activation(tmp_path: Path, ros) -> None:
    """configure -> activate -> stream -> deactivate (bag finalised, holding the stream)
    -> activate (a second bag) -> deactivate -> cleanup -> shutdown (the process exits 0);
    the input is served only while active; get_state and transition_event say so."""
    rec = tmp_path / "rec"
    pub = ros.node.create_publisher(JointState, "flywheel/joint_states", 500)  # reliable: none lost
    node = ros.spawn("node", "--managed", "--ros-args", "-p", f"record_dir:={rec}",
                     "-p", "input_qos:=reliable")
    early = dds.wait_for_line(node, "ready", dds.READY_S)
    lc = None
    try:
        lc = Lifecycle(ros)
        assert lc.state() == "unconfigured"
        assert lc.transition(T.TRANSITION_ACTIVATE) is False  # not from unconfigured
        assert lc.transition(T.TRANSITION_CONFIGURE)
        assert lc.state() == "inactive"
        assert not rec.exists()  # configured: no bag, no input yet
        assert pub.get_subscription_count() == 0

        assert lc.transition(T.TRANSITION_ACTIVATE)
        assert lc.state() == "active"
        _stream(ros, pub, 100.0, 300)
        ros.spin_for(0.5)
        assert lc.transition(T.TRANSITION_DEACTIVATE)
        assert lc.state() == "inactive"
        bags = sorted(rec.iterdir())
        assert len(bags) == 1
        first = _counts(bags[0])  # finalised on deactivate: readable while the node runs
        assert first["/flywheel/joint_states"] == 300 and first["/driveline/clutch"] == 300
        # inactive: the input subscription is gone
        assert ros.spin_until(lambda: pub.get_subscription_count() == 0, 30)

        assert lc.transition(T.TRANSITION_ACTIVATE)
        _stream(ros, pub, 500.0, 120)  # a fresh session: any stamps, its own model state
        ros.spin_for(0.5)
        assert lc.transition(T.TRANSITION_DEACTIVATE)
        bags = sorted(rec.iterdir())
        assert len(bags) == 2
        second = _counts(bags[1])
        assert second["/flywheel/joint_states"] == 120 and second["/driveline/clutch"] == 120
        assert _counts(bags[0]) == first  # the first bag left alone

        assert lc.transition(T.TRANSITION_CLEANUP)
        assert lc.state() == "unconfigured"
        assert lc.transition(T.TRANSITION_UNCONFIGURED_SHUTDOWN)
        out = node.communicate(timeout=60)[0]  # finalized: the process ends by itself
        ros.spin_for(0.5)
        goals = [e.goal_state.id for e in lc.events if e.goal_state.id < 10]  # primary states
    finally:
        if node.poll() is None:
            out = dds.stop(node)
        if lc is not None:
            lc.close()
        ros.node.destroy_publisher(pub)
    log = "".join(early) + out
    assert node.returncode == 0 and "Traceback" not in log, log[-3000:]
    assert log.count("recording closed") == 2, log[-3000:]
    assert "change_state refused: activate is not available in state unconfigured" in log
    assert goals == [State.PRIMARY_STATE_INACTIVE, State.PRIMARY_STATE_ACTIVE,
                     State.PRIMARY_STATE_INACTIVE, State.PRIMARY_STATE_ACTIVE,
                     State.PRIMARY_STATE_INACTIVE, State.PRIMARY_STATE_UNCONFIGURED,
                     State.PRIMARY_STATE_FINALIZED], goals


def test_bad_configuration_fails_configure_cleanly(tmp_path: Path, ros) -> None:
    """A bad parameter given at start, a missing vehicle config, one that is not YAML: each
    configure fails with one line and the node stays unconfigured, then configures once
    fixed through set_parameters; a recording folder that cannot be made fails activate
    with one line; structural parameters are fixed while configured; SIGTERM while active
    finalises the bag and exits 0."""
    rec = tmp_path / "rec"
    broken = tmp_path / "broken.yaml"
    broken.write_text("mass: [1, 2\n")
    node = ros.spawn("node", "--managed", "--ros-args", "-p", f"record_dir:={rec}",
                     "-p", "max_gap_s:=-1.0", "-p", f"config:={tmp_path / 'missing.yaml'}",
                     "-p", "input_qos:=reliable")
    early = dds.wait_for_line(node, "ready", dds.READY_S)  # a bad value does not end a managed node
    lc = None
    pub = ros.node.create_publisher(JointState, "flywheel/joint_states", 500)
    try:
        lc = Lifecycle(ros)
        for fix in (("max_gap_s", 0.05), ("config", str(broken)), None):
            assert lc.transition(T.TRANSITION_CONFIGURE) is False
            assert lc.state() == "unconfigured"
            if fix is not None:
                assert lc.set_param(*fix).successful
        assert not lc.set_param("max_gap_s", -2.0).successful  # checked when set, too
        assert lc.set_param("config", "config/truck_4dof.yaml").successful
        # a recording folder that cannot be made: activate fails, the node stays inactive
        (tmp_path / "a_file").write_text("")
        assert lc.set_param("record_dir", str(tmp_path / "a_file" / "rec")).successful
        assert lc.transition(T.TRANSITION_CONFIGURE)
        assert lc.transition(T.TRANSITION_ACTIVATE) is False
        assert lc.state() == "inactive"
        assert lc.transition(T.TRANSITION_CLEANUP)
        assert lc.set_param("record_dir", str(rec)).successful
        assert lc.transition(T.TRANSITION_CONFIGURE)
        assert lc.state() == "inactive"
        refused = lc.set_param("model", "2dof")
        assert not refused.successful and "fixed while the node is configured" in refused.reason
        assert lc.set_param("pp_warn_rpm", 300.0).successful  # a run-time one: fine
        assert lc.transition(T.TRANSITION_ACTIVATE)
        _stream(ros, pub, 10.0, 200)
        ros.spin_for(0.5)
    finally:
        out = dds.stop(node, signal.SIGTERM)
        if lc is not None:
            lc.close()
        ros.node.destroy_publisher(pub)
    log = "".join(early) + out
    assert node.returncode == 0 and "Traceback" not in log, log[-3000:]
    failed = [ln for ln in log.splitlines() if "configure failed" in ln]
    assert len(failed) == 3, log[-3000:]
    assert "max_gap_s must lie in [0.0001, 60], got -1.0" in failed[0]
    assert "missing.yaml: cannot read" in failed[1]
    assert "broken.yaml: not valid YAML" in failed[2]
    assert len([ln for ln in log.splitlines() if "activate failed" in ln]) == 1, log[-3000:]
    counts = _counts(next(rec.iterdir()))  # finalised on SIGTERM while active
    assert counts["/flywheel/joint_states"] == 200 == counts["/driveline/clutch"]


@pytest.mark.parametrize("state", ["unconfigured", "inactive", "active"])
def test_sigint_in_any_state_exits_0(tmp_path: Path, ros, state: str) -> None:
    """SIGINT in each primary state: exit 0, no traceback, the open bag (active) finalised."""
    rec = tmp_path / "rec"
    node = ros.spawn("node", "--managed", "--ros-args", "-p", f"record_dir:={rec}")
    early = dds.wait_for_line(node, "ready", dds.READY_S)
    lc = None
    try:
        lc = Lifecycle(ros)
        if state != "unconfigured":
            assert lc.transition(T.TRANSITION_CONFIGURE)
        if state == "active":
            assert lc.transition(T.TRANSITION_ACTIVATE)
        assert lc.state() == state
    finally:
        out = dds.stop(node, signal.SIGINT)
        if lc is not None:
            lc.close()
    log = "".join(early) + out
    assert node.returncode == 0 and "Traceback" not in log, log[-3000:]
    if state == "active":
        assert bag_summary(next(rec.iterdir()))["messages"] >= 0  # finalised: opens as it is
    else:
        assert not rec.exists()  # never active: never a bag



def _diag_values(msgs: list[DiagnosticArray]) -> dict[str, str]:
    st = [s for a in msgs for s in a.status if s.name.endswith("estimator")]
    return {kv.key: kv.value for kv in st[-1].values} if st else {}


def test_reset_metrics_and_orders_follow_the_lifecycle(ros) -> None:
    """~/reset_metrics and driveline/orders come with configure and go with cleanup: while
    inactive the service answers success false; while active the order tracks are
    published and a real Trigger client clears the windowed values; after cleanup the
    service and the publisher are gone."""
    node = ros.spawn("node", "--managed", "--ros-args", "-p", "record_dir:=''",
                     "-p", "input_qos:=reliable", "-p", "diagnostics_period_s:=0.2")
    early = dds.wait_for_line(node, "ready", dds.READY_S)
    pub = ros.node.create_publisher(JointState, "flywheel/joint_states", 500)
    orders: list[JointState] = []
    diags: list[DiagnosticArray] = []
    osub = ros.node.create_subscription(JointState, "driveline/orders", orders.append, 100)
    dsub = ros.node.create_subscription(DiagnosticArray, "/diagnostics", diags.append, 10)
    reset = ros.node.create_client(Trigger, f"{NODE}/reset_metrics")
    lc = None

    def call() -> Trigger.Response:
        fut = reset.call_async(Trigger.Request())
        assert ros.spin_until(fut.done, 60), "no reply from reset_metrics"
        return fut.result()

    try:
        lc = Lifecycle(ros)
        assert lc.transition(T.TRANSITION_CONFIGURE)
        assert reset.wait_for_service(timeout_sec=60)  # created by configure
        refused = call()
        assert not refused.success and refused.message == "not active: no metrics to reset"
        assert ros.spin_until(lambda: osub.get_publisher_count() > 0, 30)

        assert lc.transition(T.TRANSITION_ACTIVATE)
        _stream(ros, pub, 100.0, 1500)
        assert ros.spin_until(lambda: len(orders) > 5, 30), len(orders)
        ros.spin_for(0.5)
        assert list(orders[0].name) == ["order_2", "order_4", "order_6", "clutch_band"]
        before = _diag_values(diags)
        assert float(before["theta01_dot_pp_rpm"]) > 0 and "rattle_23_since_start_pct" in before
        assert call().success
        n = len(diags)
        assert ros.spin_until(lambda: len(diags) > n + 1, 10)
        after = _diag_values(diags)
        assert after["theta01_dot_pp_rpm"] == "0.00" and "rattle_23_since_start_pct" not in after

        assert lc.transition(T.TRANSITION_DEACTIVATE)
        assert lc.transition(T.TRANSITION_CLEANUP)
        assert ros.spin_until(lambda: osub.get_publisher_count() == 0
                              and not reset.service_is_ready(), 30)
    finally:
        out = dds.stop(node)
        if lc is not None:
            lc.close()
        ros.node.destroy_publisher(pub)
        ros.node.destroy_subscription(osub)
        ros.node.destroy_subscription(dsub)
        ros.node.destroy_client(reset)
    log = "".join(early) + out
    assert node.returncode == 0 and "Traceback" not in log, log[-3000:]
    assert log.count("metrics reset (~/reset_metrics)") == 1, log[-3000:]


def _children(pid: int) -> list[int]:
    with open(f"/proc/{pid}/task/{pid}/children") as fh:
        return [int(k) for k in fh.read().split()]


def test_foxglove_server_lives_from_configure_to_cleanup(ros) -> None:
    """With foxglove_port set, configure starts the server's own process (a client
    connects and sees the node's topics) and cleanup ends it (the port refuses, the
    process is gone); configure again starts it again."""
    pytest.importorskip("foxglove")
    from . import fox

    port = fox.free_port()
    node = ros.spawn("node", "--managed", "--ros-args", "-p", "record_dir:=''",
                     "-p", f"foxglove_port:={port}")
    early = dds.wait_for_line(node, "ready", dds.READY_S)
    lc = None
    try:
        lc = Lifecycle(ros)
        assert not _children(node.pid) and fox.refused(port)  # unconfigured: no server
        for _ in range(2):
            assert lc.transition(T.TRANSITION_CONFIGURE)
            assert len(_children(node.pid)) == 1
            c = fox.Client(port)
            assert "/driveline/clutch" in c.channels
            c.close()
            assert lc.transition(T.TRANSITION_CLEANUP)
            assert lc.state() == "unconfigured"
            end = time.monotonic() + 30
            while _children(node.pid) and time.monotonic() < end:
                time.sleep(0.05)
            assert not _children(node.pid) and fox.refused(port)
    finally:
        if lc is not None:
            lc.close()
        log = "".join(early) + dds.stop(node)
    assert node.returncode == 0, log[-3000:]
