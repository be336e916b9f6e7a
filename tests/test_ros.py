"""The live node over real DDS (Fast DDS from the ros-jazzy wheels), no mocks.

Every test has a ROS domain of its own (tests/dds.py) and localhost-only discovery: a node
that crashed in one test is never met by the next.
"""

from __future__ import annotations

import math
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus  # noqa: E402
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue  # noqa: E402
from rcl_interfaces.srv import SetParameters  # noqa: E402
from rclpy.duration import Duration  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64  # noqa: E402

from powertrain_sim.bag import bag_summary  # noqa: E402
from powertrain_sim.offline import estimate_bag  # noqa: E402
from powertrain_sim.ros.node import EVENTS_QOS  # noqa: E402

from . import dds  # noqa: E402
from .conftest import ROOT  # noqa: E402

pytestmark = pytest.mark.dds
DEMO = ROOT / "bags" / "startup_demo"
stop = dds.stop


def mcap_data(bag: Path) -> dict[str, list[bytes]]:
    from mcap.reader import make_reader

    out: dict[str, list[bytes]] = {}
    with next(bag.glob("*.mcap")).open("rb") as fh:
        for _, ch, m in make_reader(fh).iter_messages():
            out.setdefault(ch.topic, []).append(m.data)
    return out


def _settle(ros, counts, quiet_s: float = 2.0, limit_s: float = 30.0) -> None:
    """Spin until ``counts()`` has not changed for ``quiet_s`` (at most ``limit_s``): the
    node may still be stepping the replay's tail, and its events follow."""
    end = time.monotonic() + limit_s
    last, since = counts(), time.monotonic()
    while time.monotonic() < end and time.monotonic() - since < quiet_s:
        ros.spin_for(0.1)
        if (now := counts()) != last:
            last, since = now, time.monotonic()


def run_node_with_replay(tmp: Path, ros, rate: float, *node_args: str):
    """The node with a reliable input and ``replay --reliable``: the comparison needs every
    sample, and a best-effort one sent before the node had matched the replay's writer is
    lost (the replay sees the node first: 5 of 4001 once, on a loaded machine)."""
    rec = tmp / f"rec_{rate:g}"
    events: list[DiagnosticStatus] = []
    sub = ros.node.create_subscription(DiagnosticStatus, "driveline/events", events.append, EVENTS_QOS)
    node = ros.spawn("node", "--ros-args", "-p", f"record_dir:={rec}", "-p", "input_qos:=reliable",
                     *node_args)
    try:
        assert ros.spin_until(lambda: sub.get_publisher_count() > 0, 60.0), "events never matched"
        replay = ros.run("replay", str(DEMO), "--rate", str(rate), "--reliable",
                         "--wait-for-subscribers", "60")
        assert replay.returncode == 0, replay.stdout + replay.stderr
        # a subscriber that joins after the start-up still gets its event (latched topic)
        late: list[DiagnosticStatus] = []
        late_sub = ros.node.create_subscription(DiagnosticStatus, "driveline/events", late.append,
                                           EVENTS_QOS)
        # (start-up, rattle episodes: fewer than the 10 the topic keeps)
        ros.spin_until(lambda: bool(events) and len(late) >= len(events), 10.0)
        _settle(ros, lambda: (len(events), len(late)))
    finally:
        log = stop(node)
    _settle(ros, lambda: (len(events), len(late)))  # events the node sent as it stopped
    ros.node.destroy_subscription(sub)
    ros.node.destroy_subscription(late_sub)
    bags = sorted(rec.iterdir())
    assert len(bags) == 1, log
    assert [e.values for e in late] == [e.values for e in events], "late joiner missed events"
    return bags[0], events, log


def test_node_over_dds_equals_estimate(tmp_path: Path, ros, params) -> None:
    """Replayed over DDS at 1x (stepping on arrival) and at 3x (stepping every 10 ms), the
    node records exactly what `estimate` writes."""
    ref = tmp_path / "ref"
    estimate_bag(DEMO, ref, params)
    want = mcap_data(ref)
    for rate, batch in ((1.0, "0.0"), (3.0, "0.01")):
        bag, events, log = run_node_with_replay(tmp_path, ros, rate, "-p", f"batch_period_s:={batch}")
        got = mcap_data(bag)
        # the node also records what it says besides the outputs
        assert set(got) == {*want, "/diagnostics", "/driveline/events"}, log
        assert len(got["/driveline/events"]) == len(events) and got["/diagnostics"]
        for topic in want:
            assert got[topic] == want[topic], (rate, topic, len(got[topic]), len(want[topic]), log[-3000:])
        ups = [e for e in events if e.name.endswith(": start-up")]
        assert len(ups) == 1
        vals = {kv.key: float(kv.value) for kv in ups[0].values}
        assert 0.3 < vals["t_max_s"] < 0.6 and vals["theta01_dot_pp_rpm"] > 200
        assert bag_summary(bag)["custom_data"]["powertrain_sim.version"]


def _js(t: float, names: list[str], vel: list[float]) -> JointState:
    m = JointState()
    m.header.stamp.sec = math.floor(t)
    m.header.stamp.nanosec = round((t - math.floor(t)) * 1e9)
    m.name = names
    m.velocity = vel
    return m


def _diag_values(msgs: list[DiagnosticArray]) -> dict[str, str]:
    st = [s for a in msgs for s in a.status if s.name.endswith("estimator")]
    return {kv.key: kv.value for kv in st[-1].values} if st else {}


WRONG_TYPE = """
import time, rclpy
from std_msgs.msg import Float64
rclpy.init()
n = rclpy.create_node('wrong_type_publisher')
p = n.create_publisher(Float64, 'flywheel/joint_states', 10)
end = time.monotonic() + 60
while time.monotonic() < end:
    p.publish(Float64(data=1.0))
    rclpy.spin_once(n, timeout_sec=0.1)
"""


def test_bad_input_counted_node_survives(tmp_path: Path, ros) -> None:
    diags: list[DiagnosticArray] = []
    sub = ros.node.create_subscription(DiagnosticArray, "/diagnostics", diags.append, 10)
    # reliable input and a history above the burst: the exact counts below need every sample
    pub = ros.node.create_publisher(JointState, "flywheel/joint_states", 1000)
    wrong = subprocess.Popen([sys.executable, "-c", WRONG_TYPE], env=ros.env)  # another process: DDS refuses
    node = ros.spawn("node", "--ros-args", "-p", "record_dir:=''", "-p", "diagnostics_period_s:=0.2",
                     "-p", "input_qos:=reliable")
    try:
        assert ros.spin_until(lambda: pub.get_subscription_count() > 0, 90)
        time.sleep(0.5)
        t = 100.0
        sent = []
        for i in range(200):
            t += 0.2 if i == 150 else 1e-3  # one long gap: the model is re-initialised
            sent.append(_js(t, ["flywheel"], [80.0]))
        sent[20] = _js(100.021, ["flywheel"], [float("nan")])
        sent[25] = _js(100.026, ["flywheel"], [float("inf")])
        sent[30].velocity = [-5.0]
        sent[40] = _js(100.0, ["flywheel"], [80.0])  # stamp far back
        sent[50] = _js(sent[49].header.stamp.sec + sent[49].header.stamp.nanosec * 1e-9,
                       ["flywheel"], [80.0])  # repeated stamp
        sent[60].name = ["crankshaft"]
        sent[70].velocity = []
        sent[80].velocity = [1e6]
        for m in sent:
            pub.publish(m)
            time.sleep(0.0005)
        def done() -> bool:  # all 200 taken: the last one sent is accepted, counted last
            v = _diag_values(diags)
            return (int(v.get("input_accepted", 0)) >= 200 - 8
                    and int(v.get("skipped_wrong_type", 0)) >= 1)
        assert ros.spin_until(done, 15), str(_diag_values(diags))[-900:]
        v = _diag_values(diags)
        assert v["input_nonfinite"] == "2" and v["input_negative"] == "1" and v["input_absurd"] == "1"
        assert v["input_gaps"] == "1"
        assert v["input_backwards"] == "1" and v["input_repeated"] == "1"
        assert v["skipped_wrong_joint"] == "1" and v["skipped_empty_velocity"] == "1"
        assert v["input_accepted"] == str(200 - 8)
        assert node.poll() is None  # still running
    finally:
        log = stop(node)
        ros.node.destroy_publisher(pub)
        wrong.kill()
        wrong.wait()
        ros.node.destroy_subscription(sub)
    assert "Traceback" not in log, log[-3000:]


def _set(ros, name: str, value: object):
    cli = ros.node.create_client(SetParameters, "/driveline_estimator/set_parameters")
    assert cli.wait_for_service(timeout_sec=30)
    pv = ParameterValue()
    if isinstance(value, int):
        pv.type, pv.integer_value = ParameterType.PARAMETER_INTEGER, value
    elif isinstance(value, float):
        pv.type, pv.double_value = ParameterType.PARAMETER_DOUBLE, value
    else:
        pv.type, pv.string_value = ParameterType.PARAMETER_STRING, str(value)
    reply = ros.call(cli, SetParameters.Request(parameters=[Parameter(name=name, value=pv)]))
    ros.node.destroy_client(cli)
    return reply.results[0]


def test_runtime_parameters_validated(ros) -> None:
    diags: list[DiagnosticArray] = []
    sub = ros.node.create_subscription(DiagnosticArray, "/diagnostics", diags.append, 10)
    pub = ros.node.create_publisher(JointState, "flywheel/joint_states", 50)
    node = ros.spawn("node", "--ros-args", "-p", "record_dir:=''", "-p", "diagnostics_period_s:=0.2")
    try:
        ok = _set(ros, "rattle_warn_pct", 20.0)
        assert ok.successful
        bad = _set(ros, "rattle_warn_pct", 90.0)  # above rattle_error_pct (60)
        assert not bad.successful and "warn <= error" in bad.reason
        assert not _set(ros, "pp_warn_rpm", -3.0).successful  # outside its range
        assert _set(ros, "pp_warn_rpm", 300).successful  # an integer for a double
        ro = _set(ros, "model", "2dof")  # structural: read-only
        assert not ro.successful
        # the flywheel joint can be renamed at run time: it applies to the next message
        assert _set(ros, "flywheel_joint", "crankshaft").successful
        assert ros.spin_until(lambda: pub.get_subscription_count() > 0, 30)
        time.sleep(0.5)
        for i in range(21):
            pub.publish(_js(100.0 + i * 1e-3, ["flywheel" if i == 20 else "crankshaft"], [80.0]))
            time.sleep(0.001)
        assert ros.spin_until(lambda: _diag_values(diags).get("skipped_wrong_joint") == "1", 10)
        assert _diag_values(diags)["input_accepted"] == "20"
    finally:
        stop(node)
        ros.node.destroy_publisher(pub)
        ros.node.destroy_subscription(sub)


def test_fixed_rate_mode_and_sigterm(tmp_path: Path, ros) -> None:
    rec = tmp_path / "hil"
    got: list[Float64] = []
    sub = ros.node.create_subscription(Float64, "driveline/metrics/rattle_23", got.append, 1000)
    pub = ros.node.create_publisher(Float64, "flywheel/joint_states", 10)
    node = ros.spawn("node", "--ros-args", "-p", "mode:=fixed-rate", "-p", "rate_hz:=200.0",
                 "-p", "input_type:=float64", "-p", "input_units:=rpm", "-p", f"record_dir:={rec}")
    try:
        assert ros.spin_until(lambda: pub.get_subscription_count() > 0
                          and sub.get_publisher_count() > 0, 90)
        for _ in range(20):
            pub.publish(Float64(data=800.0))
            ros.spin_for(0.05)
        ros.spin_for(1.0)
    finally:
        log = stop(node, signal.SIGTERM)
        ros.node.destroy_subscription(sub)
        ros.node.destroy_publisher(pub)
    assert len(got) > 100, log  # published every tick, input held after it stopped
    bag = next(rec.iterdir())
    info = bag_summary(bag)  # finalised on SIGTERM: readable with its summary
    counts = {t["topic"]: t["count"] for t in info["topics"]}
    assert counts["/driveline/metrics/rattle_23"] > 100 and counts["/flywheel/joint_states"] >= 1


def test_namespace_and_remap(ros) -> None:
    got: list[Float64] = []
    sub = ros.node.create_subscription(Float64, "/truck/driveline/metrics/theta01_dot_pp", got.append, 100)
    pub = ros.node.create_publisher(JointState, "/truck/sensors/flywheel", 10)
    node = ros.spawn("node", "--ros-args", "-r", "__ns:=/truck", "-r",
                 "flywheel/joint_states:=sensors/flywheel", "-p", "record_dir:=''")
    try:
        assert ros.spin_until(lambda: pub.get_subscription_count() > 0
                          and sub.get_publisher_count() > 0, 90)
        time.sleep(0.5)
        for i in range(50):
            pub.publish(_js(10.0 + i * 1e-3, ["flywheel"], [50.0]))
            time.sleep(0.002)
        assert ros.spin_until(lambda: len(got) >= 49, 10)
    finally:
        stop(node)
        ros.node.destroy_subscription(sub)
        ros.node.destroy_publisher(pub)
    assert np.all(np.isfinite([m.data for m in got]))


def test_params_file_lists_every_declared_parameter() -> None:
    import yaml

    from powertrain_sim.ros.parameters import SPECS

    doc = yaml.safe_load((ROOT / "config" / "driveline_estimator.yaml").read_text())
    values = doc["driveline_estimator"]["ros__parameters"]
    assert set(values) == set(SPECS)
    for name, spec in SPECS.items():
        if name != "config":
            assert values[name] == spec.default, name


def test_colcon_package_installs_a_working_node(tmp_path: Path, ros) -> None:
    """ros_ws/ builds with colcon (from PyPI) and the installed entry point runs the node."""
    colcon = Path(sys.executable).with_name("colcon")
    if not colcon.exists():
        pytest.skip("colcon-common-extensions not installed")
    build = subprocess.run([str(colcon), "build", "--base-paths", str(ROOT / "ros_ws" / "src"),
                            "--build-base", str(tmp_path / "build"), "--install-base",
                            str(tmp_path / "install")], cwd=tmp_path, capture_output=True,
                           text=True, timeout=300)
    assert build.returncode == 0, build.stdout + build.stderr
    exe = tmp_path / "install" / "powertrain_sim_ros" / "lib" / "powertrain_sim_ros" / "driveline_estimator"
    assert exe.exists()
    assert exe.with_name("driveline_estimator_managed").exists()  # the lifecycle node
    share = tmp_path / "install" / "powertrain_sim_ros" / "share" / "powertrain_sim_ros"
    assert (share / "launch" / "driveline_estimator.launch.py").exists()
    params = tmp_path / "install" / "powertrain_sim_ros" / "share" / "powertrain_sim_ros" / "config"
    diags: list[DiagnosticArray] = []
    sub = ros.node.create_subscription(DiagnosticArray, "/diagnostics", diags.append, 10)
    cmd = (f"source {tmp_path / 'install' / 'setup.bash'} && exec {exe} --ros-args --params-file "
           f"{params / 'driveline_estimator.yaml'} -p \"record_dir:=''\"")
    proc = subprocess.Popen(["bash", "-c", cmd], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True, cwd=tmp_path, env=ros.env)
    try:
        assert ros.spin_until(lambda: any(s.name == "driveline_estimator: estimator"
                                           for a in diags for s in a.status), 60)
    finally:
        out = stop(proc)
        ros.node.destroy_subscription(sub)
    assert proc.returncode == 0, out


def test_replay_options(ros) -> None:
    """--topics, --remap, --start-offset and --clock, received over DDS."""
    from rosgraph_msgs.msg import Clock

    got: list[bytes] = []
    clocks: list[Clock] = []
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    best_effort = QoSProfile(depth=5000, reliability=ReliabilityPolicy.BEST_EFFORT)  # as recorded
    sub = ros.node.create_subscription(JointState, "/replayed/flywheel", got.append, best_effort, raw=True)
    csub = ros.node.create_subscription(Clock, "/clock", clocks.append, 5000)
    proc = ros.spawn("replay", str(DEMO), "--topics", "/flywheel/joint_states", "--remap",
                 "/flywheel/joint_states:=/replayed/flywheel", "--start-offset", "3.0", "--rate", "2",
                 "--clock", "--wait-for-subscribers", "30")
    try:
        ros.spin_until(lambda: proc.poll() is not None, 60)
        ros.spin_for(1.0)
    finally:
        out = proc.communicate(timeout=30)[0]
        ros.node.destroy_subscription(sub)
        ros.node.destroy_subscription(csub)
    assert "1001 messages published" in out  # 3.0 s .. 4.0 s of a 1 kHz bag
    assert len(got) >= 990
    assert clocks and clocks[0].clock.sec == 1_767_225_603  # the bag's clock, from 3 s on



@pytest.mark.parametrize("batch", ["0.0", "0.01"])
def test_use_sim_time_with_replayed_clock(tmp_path: Path, ros, batch: str) -> None:
    """A Float64 input is stamped on arrival by the node's clock: with use_sim_time and
    `replay --clock` that clock is the bag's, so outputs carry the bag's time. Arrivals that
    share a /clock tick repeat a stamp, those before the first /clock have no time: both
    rejected and counted, every sample accounted for."""
    from powertrain_sim.bag import BagWriter, Topic
    from powertrain_sim.bag.cdr import encode_float64

    bag = tmp_path / "float_input"
    start = 1_767_225_600 * 1_000_000_000
    ns = start + np.arange(1000, dtype=np.int64) * 1_000_000
    with BagWriter(bag, [Topic("/flywheel/joint_states", "std_msgs/msg/Float64")]) as w:
        w.write_many(["/flywheel/joint_states"], ns, encode_float64(np.full(1000, 80.0)))
    diags: list[DiagnosticArray] = []
    dsub = ros.node.create_subscription(DiagnosticArray, "/diagnostics", diags.append, 10)
    node = ros.spawn("node", "--ros-args", "-p", "use_sim_time:=true", "-p", "input_type:=float64",
                 "-p", f"record_dir:={tmp_path / 'rec'}", "-p", f"batch_period_s:={batch}")

    keys = ("input_accepted", "input_rejected", "input_held", "skipped_lost_in_dds",
            "skipped_no_clock")
    early: list[str] = []

    def accounted() -> bool:  # samples the best-effort input lost in DDS are counted too
        v = _diag_values(diags)  # (and a loaded machine's /clock may jump: a gap, held first)
        return bool(v) and sum(int(v[k]) for k in keys) == 1000

    try:
        # the node up first: its /clock and input readers then match the replay's writers
        # while it idles, not while it loads its kernels (a replay of 1 s that ended before
        # the node's /clock reader had matched left every sample waiting for a clock, in 1
        # of 10 fresh-clone runs on 2026-12-25, the likely cause: pytest cut off the counts)
        early = dds.wait_for_line(node, "ready", dds.READY_S)
        replay = ros.run("replay", str(bag), "--clock",
                                 "--wait-for-subscribers", "90")
        assert replay.returncode == 0, replay.stderr
        # diagnostics run on the steady clock: they keep coming after the bag's clock stopped
        ok = ros.spin_until(accounted, 30)
    finally:
        log = stop(node)
        ros.node.destroy_subscription(dsub)
    v = _diag_values(diags)
    assert ok, ({k: v.get(k) for k in keys}, len(diags), "".join(early) + log[-3000:])
    got = mcap_data(next((tmp_path / "rec").iterdir()))["/driveline/clutch"]
    assert len(got) == int(v["input_accepted"]) > 0, log  # one output per accepted sample
    stamps = np.array([int(np.frombuffer(r[4:8], "<i4")[0]) * 10**9 + int(np.frombuffer(r[8:12], "<u4")[0])
                       for r in got])
    assert stamps.min() >= start and stamps.max() <= ns[-1] + 10**9  # the bag's time, not wall time


def test_input_before_the_first_clock_is_held(tmp_path: Path, ros) -> None:
    """With use_sim_time, samples that arrive before any /clock are held and logged at the
    first /clock, none lost; arrival-stamped Float64 samples then share that stamp (one
    accepted, the rest counted as repeated)."""
    from rosgraph_msgs.msg import Clock

    diags: list[DiagnosticArray] = []
    dsub = ros.node.create_subscription(DiagnosticArray, "/diagnostics", diags.append, 10)
    pub = ros.node.create_publisher(Float64, "flywheel/joint_states", 10)  # reliable: none lost
    clock = ros.node.create_publisher(Clock, "/clock", 10)
    node = ros.spawn("node", "--ros-args", "-p", "use_sim_time:=true", "-p", "input_type:=float64",
                 "-p", f"record_dir:={tmp_path / 'rec'}", "-p", "diagnostics_period_s:=0.2")
    try:
        assert ros.spin_until(lambda: pub.get_subscription_count() > 0
                          and clock.get_subscription_count() > 0, 90)
        time.sleep(0.5)
        for _ in range(5):
            pub.publish(Float64(data=80.0))
        ros.spin_for(1.0)  # received, held: no time to log them at yet
        msg = Clock()
        msg.clock.sec = 1_767_225_600
        clock.publish(msg)
        ros.spin_for(0.5)
        pub.publish(Float64(data=80.0))

        def counted() -> bool:
            v = _diag_values(diags)
            return bool(v) and int(v["input_accepted"]) + int(v["input_repeated"]) == 6
        ok = ros.spin_until(counted, 15)
    finally:
        log = stop(node)
        ros.node.destroy_subscription(dsub)
        ros.node.destroy_publisher(pub)
        ros.node.destroy_publisher(clock)
    v = _diag_values(diags)
    assert ok, (v, log[-2000:])
    assert v["input_accepted"] == "1" and v["skipped_no_clock"] == "0"
    from mcap.reader import make_reader

    with next(next((tmp_path / "rec").iterdir()).glob("*.mcap")).open("rb") as fh:
        times = [m.log_time for _, ch, m in make_reader(fh).iter_messages()
                 if ch.topic == "/flywheel/joint_states"]
    assert times == [1_767_225_600 * 10**9] * 6  # all recorded, at the first /clock, not at 0


def test_direct_subscription_takes_what_the_executor_leaves(ros) -> None:
    """A DirectSubscription's messages reach its callback through ``spin`` on its own
    thread, and never through rclpy's executor: spun, the executor leaves them queued for
    ``take``."""
    import threading

    from rclpy.qos import QoSProfile
    from rclpy.serialization import deserialize_message

    from powertrain_sim.ros.direct import DirectSubscription

    got: list[bytes] = []
    direct = DirectSubscription(ros.node, Float64, "direct_test", got.append, QoSProfile(depth=100))
    pub = ros.node.create_publisher(Float64, "direct_test", 100)
    thread = threading.Thread(target=direct.spin, daemon=True)
    thread.start()
    try:
        assert ros.spin_until(lambda: pub.get_subscription_count() > 0, 30)
        for i in range(20):
            pub.publish(Float64(data=float(i)))
        assert ros.spin_until(lambda: len(got) == 20, 10)
        assert [deserialize_message(r, Float64).data for r in got] == [float(i) for i in range(20)]
    finally:
        direct.stop()
        thread.join(timeout=5)
    assert not thread.is_alive()
    pub.publish(Float64(data=99.0))
    ros.spin_for(1.0)  # the executor runs nothing of the direct subscription
    assert len(got) == 20
    left = direct.take()
    assert left is not None and deserialize_message(left, Float64).data == 99.0
    direct.destroy()
    ros.node.destroy_subscription(direct.sub)
    ros.node.destroy_publisher(pub)


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
@pytest.mark.parametrize("moment", ["compiling", "before_first", "mid_stream", "after_last"])
def test_signal_finalises_the_recording(tmp_path: Path, ros, sig: int, moment: str) -> None:
    """SIGINT or SIGTERM while the node compiles its kernels (an empty numba cache), before
    the first sample, in the middle of a 1 kHz stream, or right after its last sample: the
    node exits 0 with no native crash and its bag is finalised (summary and footer:
    readable without recovery), holding every sample it took."""
    rec = tmp_path / "rec"
    # reliable input, a history as deep as the stream: every sample published before the
    # signal reaches the node
    pub = ros.node.create_publisher(JointState, "flywheel/joint_states", 1000)
    cold = {"NUMBA_CACHE_DIR": str(tmp_path / "numba")} if moment == "compiling" else {}
    node = ros.spawn("node", "--ros-args", "-p", f"record_dir:={rec}", "-p", "input_qos:=reliable",
                     **cold)
    early = dds.wait_for_line(node, "configuring" if moment == "compiling" else "ready", dds.READY_S)
    signalled = False
    try:
        if moment != "compiling":
            assert ros.spin_until(lambda: pub.get_subscription_count() > 0, 30)
        if moment in ("mid_stream", "after_last"):
            for i in range(400):
                pub.publish(_js(50.0 + i * 1e-3, ["flywheel"], [80.0 + 10 * math.sin(i / 20)]))
                if moment == "mid_stream" and i == 200:
                    node.send_signal(sig)  # once: a second signal would end it the hard way
                    signalled = True
                time.sleep(0.001)
            if moment == "after_last":  # delivered (acknowledged), taken or not
                assert pub.wait_for_all_acked(Duration(seconds=30))
    finally:
        rest = node.communicate(timeout=60)[0] if signalled else stop(node, sig)
        log = "".join(early) + rest
        ros.node.destroy_publisher(pub)
    assert node.returncode == 0, log[-3000:]
    assert "Traceback" not in log, log[-3000:]
    assert moment == "compiling" or "recording closed" in log, log[-3000:]
    if moment == "compiling":  # stopped before it was up: no bag was opened yet
        assert "ready" not in log and not (rec.exists() and any(rec.iterdir())), log[-3000:]
        return
    info = bag_summary(next(rec.iterdir()))  # finalised: opens without `bag recover`
    counts = {t["topic"]: t["count"] for t in info["topics"]}
    n_in = counts["/flywheel/joint_states"]
    if moment == "before_first":  # /diagnostics (recorded) may have reported once meanwhile
        assert sum(n for t, n in counts.items() if t != "/diagnostics") == 0, counts
    else:
        # mid-stream: what the node had received when the signal came (it takes what DDS
        # holds at the stop); after the last: all of it
        assert n_in > 0 if moment == "mid_stream" else n_in == 400
        assert counts["/driveline/clutch"] == n_in  # every sample taken was also stepped


def test_start_up_parameters_checked(tmp_path: Path, ros) -> None:
    """An integer for a double (-p and a params file alike) is that double; a value out of
    range, or of the wrong type, ends the node with one line and status 2."""
    pfile = tmp_path / "p.yaml"
    pfile.write_text("driveline_estimator:\n  ros__parameters:\n    pp_error_rpm: 900\n")
    node = ros.spawn("node", "--ros-args", "--params-file", str(pfile), "-p", "pp_warn_rpm:=300",
                     "-p", "record_dir:=''")
    early = dds.wait_for_line(node, "ready", dds.READY_S)
    log = "".join(early) + stop(node)
    assert node.returncode == 0 and "Traceback" not in log, log
    for arg, why in (("pp_warn_rpm:=-5.0", "pp_warn_rpm must lie in [0, 100000]"),
                     ("model:=4", "model must be a string"),
                     ("max_gap_s:=fast", "max_gap_s must be a number")):
        out = ros.run("node", "--ros-args", "-p", arg, "-p", "record_dir:=''", timeout=90)
        assert out.returncode == 2, out.stdout + out.stderr
        lines = (out.stdout + out.stderr).strip().splitlines()
        assert lines == [f"driveline_estimator: error: {why}" + lines[0].split(why, 1)[1]], lines


def test_time_that_jumps_is_recovered(tmp_path: Path, ros) -> None:
    """One sample stamped far in the future is rejected without blocking the stream; a
    publisher that restarts its stamps (a loop) re-initialises the model: every later
    sample is stepped, the count says so, and the status does not stay WARN."""
    diags: list[DiagnosticArray] = []
    sub = ros.node.create_subscription(DiagnosticArray, "/diagnostics", diags.append, 10)
    # Every one of the 600 samples is counted below, so none may be lost: a reliable input
    # (the node's default, sensor data, is best effort: a loaded machine drops samples),
    # and a publisher history longer than the burst (a reliable KEEP_LAST writer overwrites
    # samples the node has not acknowledged yet, e.g. before its reader has matched ours)
    pub = ros.node.create_publisher(JointState, "flywheel/joint_states", 1000)
    node = ros.spawn("node", "--ros-args", "-p", f"record_dir:={tmp_path / 'rec'}",
                     "-p", "input_qos:=reliable", "-p", "diagnostics_period_s:=0.2")
    early: list[str] = []

    def reports() -> list[DiagnosticStatus]:
        return [s for a in diags for s in a.status if s.name.endswith("estimator")]

    try:  # (the node stopped whatever happens: a node left running would outlive its domain's lock)
        early = dds.wait_for_line(node, "ready", dds.READY_S)
        assert ros.spin_until(lambda: pub.get_subscription_count() > 0, 30)
        stamps = [100.0 + i * 1e-3 for i in range(300)]
        stamps[100] = 1e6  # far in the future
        stamps += [100.0 + i * 1e-3 for i in range(300)]  # the publisher starts over
        for t in stamps:
            pub.publish(_js(t, ["flywheel"], [80.0]))
            time.sleep(0.0005)

        def done() -> bool:
            v = _diag_values(diags)
            return bool(v) and int(v["input_accepted"]) + int(v["input_future"]) == 600

        ok = ros.spin_until(done, 60)
        # the report after the one that counted the whole stream (no fixed sleep: a loaded
        # machine can take longer than a second between two reports)
        n_done = len(reports())
        after = ok and ros.spin_until(lambda: len(reports()) > n_done, 30)
    finally:
        log = "".join(early) + stop(node)
        ros.node.destroy_subscription(sub)
        ros.node.destroy_publisher(pub)
    v = _diag_values(diags)
    assert ok, (v, log[-2000:])
    assert after, ("no report after the stream", log[-2000:])
    assert (v["input_future"], v["input_time_resets"], v["input_backwards"]) == ("1", "1", "0")
    # the rejection warned once (in the report that counted it), not for good
    assert "rejected" not in reports()[n_done].message, [r.message for r in reports()[-5:]]
    counts = {t["topic"]: t["count"] for t in bag_summary(next((tmp_path / "rec").iterdir()))["topics"]}
    assert counts["/driveline/clutch"] == 599


def test_output_qos_sensor_data_and_a_split_zstd_recording(tmp_path: Path, ros, params) -> None:
    """``output_qos:=sensor_data``: the high-rate outputs are offered best effort (REP-2003),
    a sensor-data subscriber gets them and the recording says so. A split input bag replays
    whole, and the node's recording, split every 0.5 s into zstd-chunked files (each
    finalised), holds exactly what ``estimate`` writes."""
    from mcap.reader import make_reader
    from rclpy.qos import ReliabilityPolicy, qos_profile_sensor_data

    from .test_bag_split import _check_file, _meta, _split_copy

    split = tmp_path / "demo_split"
    _split_copy(DEMO, split, 1.0)
    ref = tmp_path / "ref"
    estimate_bag(DEMO, ref, params)
    want = mcap_data(ref)
    rec = tmp_path / "rec"
    got: list[JointState] = []
    sub = ros.node.create_subscription(JointState, "driveline/clutch", got.append,
                                       qos_profile_sensor_data)
    node = ros.spawn("node", "--ros-args", "-p", f"record_dir:={rec}", "-p", "input_qos:=reliable",
                     "-p", "output_qos:=sensor_data", "-p", "max_bag_duration:=0.5",
                     "-p", "record_compression:=zstd")
    try:
        assert ros.spin_until(lambda: sub.get_publisher_count() > 0, 90.0), "outputs never matched"
        offered = ros.node.get_publishers_info_by_topic("/driveline/clutch")
        assert [i.qos_profile.reliability for i in offered] == [ReliabilityPolicy.BEST_EFFORT]
        replay = ros.run("replay", str(split), "--wait-for-subscribers", "60")
        assert replay.returncode == 0, replay.stdout + replay.stderr
        ros.spin_for(1.0)
    finally:
        log = stop(node)
        ros.node.destroy_subscription(sub)
    assert got, log[-3000:]  # a best-effort subscriber gets them
    bag = next(rec.iterdir())
    files = [bag / f for f in _meta(bag)["relative_file_paths"]]
    assert len(files) >= 8, log[-3000:]
    data: dict[str, list[bytes]] = {}
    for f in files:
        _check_file(f)
        with f.open("rb") as fh:
            reader = make_reader(fh)
            assert {c.compression for c in reader.get_summary().chunk_indexes} <= {"zstd"}
            for _, ch, m in reader.iter_messages():
                data.setdefault(ch.topic, []).append(m.data)
    for topic in want:
        assert data[topic] == want[topic], (topic, len(data[topic]), len(want[topic]))
    qos = {e["topic_metadata"]["name"]: e["topic_metadata"]["offered_qos_profiles"][0]
           for e in _meta(bag)["topics_with_message_count"]}
    assert qos["/driveline/clutch"]["reliability"] == "best_effort"
    assert qos["/driveline/clutch"]["depth"] == 5
    assert qos["/driveline/events"]["durability"] == "transient_local"


def test_recording_stopped_for_a_low_disk_is_said_in_diagnostics(tmp_path: Path, ros) -> None:
    """A disk with less free space than ``record_min_free_mb`` (here: any disk): the node
    says so in /diagnostics (ERROR, the reason first in the message) and in its log, keeps
    estimating, and leaves a finalised, empty bag."""
    rec = tmp_path / "rec"
    diags: list[DiagnosticArray] = []
    sub = ros.node.create_subscription(DiagnosticArray, "/diagnostics", diags.append, 10)
    # all 200 samples are counted: a history longer than the burst, so that a reliable
    # KEEP_LAST writer never overwrites one the node has not acknowledged (its reader may
    # match ours only after the burst has begun)
    pub = ros.node.create_publisher(JointState, "flywheel/joint_states", 1000)
    node = ros.spawn("node", "--ros-args", "-p", f"record_dir:={rec}", "-p", "input_qos:=reliable",
                     "-p", "record_min_free_mb:=1e9")
    early: list[str] = []

    def values() -> dict[str, str]:
        st = diags[-1].status[0]
        return {kv.key: kv.value for kv in st.values}

    try:  # (the node stopped whatever happens: a node left running would outlive its domain's lock)
        early = dds.wait_for_line(node, "ready", dds.READY_S)
        assert ros.spin_until(lambda: pub.get_subscription_count() > 0, 30)
        for i in range(200):
            pub.publish(_js(50.0 + i * 1e-3, ["flywheel"], [80.0]))
            time.sleep(0.001)
        assert ros.spin_until(lambda: bool(diags) and values().get("input_accepted") == "200", 30)
    finally:
        log = "".join(early) + stop(node)
        ros.node.destroy_subscription(sub)
        ros.node.destroy_publisher(pub)
    st = diags[-1].status[0]
    assert st.level == DiagnosticStatus.ERROR and st.message.startswith("recording stopped: disk low")
    assert values()["recording_state"].startswith("stopped: disk low")
    assert "recording stopped, estimation goes on: disk low" in log and "Traceback" not in log
    assert bag_summary(next(rec.iterdir()))["messages"] == 0
