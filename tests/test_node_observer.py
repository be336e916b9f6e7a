"""The node in observer mode (issue 14 section 3): the hub speed held per flywheel sample,
the live session equal to the ``Observer`` it drives, ``driveline/uncertainty`` published
and recorded; over real DDS the plain node with flywheel and hub publishers, and a bad
``estimator_mode`` refused in one line (plain node) or by configure (managed node)."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest

from powertrain_sim.live.hub import HubHold
from powertrain_sim.live.monitor import Monitor, Thresholds
from powertrain_sim.live.session import InputSpec, LiveSession, RecordingSpec
from powertrain_sim.models import frame as F
from powertrain_sim.observe import Observer
from powertrain_sim.observe.truth import truth_case
from powertrain_sim.outputs import OUTPUT_TOPICS, UNCERTAINTY_JOINTS, read_driveline, read_uncertainty

T0_NS = 1_767_225_600_000_000_000
#: the rattle and pp levels out of the way: the status message is the observer's
QUIET = Thresholds(pp_warn_rpm=1e5, pp_error_rpm=1e5, rattle_warn_pct=1e3, rattle_error_pct=1e3)
N = 300  # samples of the truth case streamed (0.3 s at 1 kHz)
#: the frame columns whose sigma driveline/uncertainty carries
SIGMA_COLS = (F.THETA01, F.THETA12, F.DELTA23, F.DELTA34, F.OMEGA1, F.OMEGA2, F.OMEGA3,
              F.OMEGA4, F.T01, F.F23, F.F34)


@pytest.fixture(scope="module")
def case(params):
    return truth_case(params, seed=3, duration_s=N * 1e-3)


def _stamps(case) -> np.ndarray:
    return T0_NS + np.rint(case.trace.t[:N] * 1e9).astype(np.int64)


def _js(names: tuple[str, ...], ns: np.ndarray, w: np.ndarray) -> list[bytes]:
    from powertrain_sim.bag.cdr import JointStateLayout

    lay = JointStateLayout.build(names)
    k = len(names)
    return lay.encode(ns, np.zeros((ns.size, k)), np.tile(w[:, None], (1, k)), np.zeros((ns.size, k)))


def test_hub_hold_takes_the_latest_sample_not_too_old() -> None:
    hold = HubHold(max_age_ns=2_000_000)
    hold.add(np.array([1_000_000, 3_000_000, 7_000_000]), np.array([10.0, 30.0, 70.0]))
    hold.add(np.array([2_000_000]), np.array([np.inf]))  # not finite: ignored
    got = hold.at(np.array([500_000, 1_000_000, 2_999_999, 3_000_000, 5_000_000, 5_000_001,
                            6_999_999, 8_000_000]))
    want = [np.nan, 10.0, 10.0, 30.0, 30.0, np.nan, np.nan, 70.0]
    np.testing.assert_array_equal(got, want)  # a later sample (7 ms) waits for its stamp
    assert (hold.received, hold.used, hold.missing, hold.last_ok) == (3, 5, 3, True)
    hold.add(np.array([100_000]), np.array([1.0]))  # time went back over a second? no: 6.9 ms
    assert hold.at(np.array([150_000]))[0] == 1.0
    hold.add(np.array([5_000_000_000]), np.array([5.0]))
    hold.add(np.array([1_000_000_000]), np.array([2.0]))  # 4 s back: the held ones dropped
    np.testing.assert_array_equal(hold.at(np.array([1_000_000_000, 5_000_000_000])), [2.0, np.nan])
    assert hold.last_ok is False
    with pytest.raises(ValueError, match="max_age_ns"):
        HubHold(-1)


def test_hub_hold_one_at_a_time_is_the_arrays_path() -> None:
    """``add_one`` (the node's call per message) holds what ``add`` holds for the same
    samples: in order, out of order, equal stamps, non-finite, a jump back, past ``keep``."""
    stamps = [1, 5, 3, 3, 7, 7, 2_000_000_000, 500, 600, *range(700, 800)]
    speeds = [1.0, 5.0, 3.0, 3.5, np.nan, 7.0, 2.0, 0.5, np.inf, *np.arange(100.0)]
    one, arrays = HubHold(10**9, keep=16), HubHold(10**9, keep=16)
    for a, b in zip(stamps, speeds, strict=True):
        one.add_one(a, float(b))
        arrays.add(np.array([a]), np.array([b]))
        assert (one._ns, one._w, one.received) == (arrays._ns, arrays._w, arrays.received)
    queries = np.array([0, 2, 3, 4, 6, 650, 720, 799, 10**10], dtype=np.int64)
    np.testing.assert_array_equal(one.at(queries), arrays.at(queries))


def test_session_drives_the_observer_and_records_its_uncertainty(params, case, tmp_path) -> None:
    """Hub then flywheel message of each sample: the session's outputs are the Observer's
    own for those hub speeds (one code path), driveline/uncertainty holds its sigmas; with
    no hub input it predicts only and says so once, and in the status."""
    ns = _stamps(case)
    w, hub = case.trace.omega0[:N], case.hub[:N]
    ref = Observer(params).push_ns(ns, w, hub)
    now, logged = [T0_NS], []
    names = {n: "/" + n for n, _ in OUTPUT_TOPICS}
    rec = RecordingSpec(tmp_path, "/flywheel/joint_states", True, names, {},
                        hub_topic="/clutch_hub/joint_states",
                        uncertainty_topic="/driveline/uncertainty")
    mon = Monitor(params, QUIET, estimator=Observer(params), clock=lambda: 0.0)
    s = LiveSession(mon, InputSpec(), lambda: now[0], lambda: 0.0,
                    lambda text, _err: logged.append(text), rec)
    sigmas: list[np.ndarray] = []
    s.on_uncertainty = sigmas.append
    fly = _js(("flywheel",), ns, w)
    for raw_hub, raw in zip(_js(("clutch_hub_joint",), ns, hub), fly, strict=True):
        s.receive_hub(raw_hub)
        s.receive(raw)
        s.drain(lambda _m: None)
    st = mon.status()
    assert st.values["estimator_mode"] == "observer" and st.message == "running"
    assert st.values["observer_samples_corrected"] == str(N), st.values
    assert st.values["observer_samples_predicted_only"] == "0"
    assert not any("predicting only" in line for line in logged), logged
    bag = s.close(lambda _m: None)
    assert bag is not None and len(sigmas) == N
    got = read_driveline(bag)
    assert got.frames.shape[0] == N
    np.testing.assert_allclose(got.frames[:, F.OMEGA1], ref.frames[:, F.OMEGA1], rtol=1e-12)
    np.testing.assert_allclose(got.frames[:, F.THETA01], ref.frames[:, F.THETA01], rtol=1e-12,
                               atol=1e-15)
    unc = read_uncertainty(bag)
    assert unc is not None
    stamps, std = unc
    np.testing.assert_array_equal(stamps, ns)
    assert ref.std is not None
    np.testing.assert_array_equal(std[:, SIGMA_COLS], ref.std[:, SIGMA_COLS])
    assert np.isnan(np.delete(std, SIGMA_COLS, axis=1)).all()  # none published: NaN
    assert (std[1:, F.THETA01] > 0).all() and len(UNCERTAINTY_JOINTS) == 8

    # no hub input at all: the same flywheel stream, predicting only, said once
    logged.clear()
    mon = Monitor(params, QUIET, estimator=Observer(params), clock=lambda: 0.0)
    s = LiveSession(mon, InputSpec(), lambda: now[0], lambda: 0.0,
                    lambda text, _err: logged.append(text))
    for raw in fly[:50]:
        s.receive(raw)
        s.drain(lambda _m: None)
    assert [line for line in logged if "observer" in line] == [
        "observer: no measured hub speed on clutch_hub/joint_states for the latest flywheel "
        "sample: predicting only"], logged
    st = mon.status()
    assert "predicting only" in st.message and st.values["observer_samples_corrected"] == "0"
    assert st.values["observer_hub"].startswith("predicting only")


# --- over real DDS ------------------------------------------------------------------------
@pytest.fixture(scope="module")
def compiled(params) -> None:
    pytest.importorskip("rclpy")
    from powertrain_sim.ros.node import compile_kernels

    compile_kernels(params, observer=True)  # into the shared cache: spawned nodes start fast


@pytest.mark.dds
def test_node_in_observer_mode_publishes_and_records_every_sample(compiled, case,
                                                                  tmp_path: Path) -> None:
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.qos import QoSProfile
    from sensor_msgs.msg import JointState

    from . import dds

    ns = _stamps(case)
    fly = _js(("flywheel",), ns, case.trace.omega0[:N])
    hub = _js(("clutch_hub_joint",), ns, case.hub[:N])
    rec = tmp_path / "rec"
    qos = QoSProfile(depth=1000)  # reliable
    with dds.session() as ros:
        outs: list[bytes] = []
        uncs: list[JointState] = []
        diags: list[DiagnosticArray] = []
        out_sub = ros.node.create_subscription(JointState, "driveline/clutch", outs.append, qos,
                                               raw=True)
        unc_sub = ros.node.create_subscription(JointState, "driveline/uncertainty", uncs.append, qos)
        ros.node.create_subscription(DiagnosticArray, "/diagnostics", diags.append, 100)
        fly_pub = ros.node.create_publisher(JointState, "flywheel/joint_states", qos)
        hub_pub = ros.node.create_publisher(JointState, "clutch_hub/joint_states", qos)
        node = ros.spawn("node", "--ros-args", "-p", "estimator_mode:=observer", "-p",
                         "input_qos:=reliable", "-p", f"record_dir:={rec}", "-p",
                         "diagnostics_period_s:=0.2")
        try:
            early = dds.wait_for_line(node, "ready", dds.READY_S)
            # both sides of discovery: the node's inputs matched our publishers, and our
            # subscriptions its outputs (a volatile writer sends nothing to a reader it has
            # not matched yet: 299 of 300 once, under load)
            assert ros.spin_until(lambda: fly_pub.get_subscription_count() > 0
                                  and hub_pub.get_subscription_count() > 0
                                  and out_sub.get_publisher_count() > 0
                                  and unc_sub.get_publisher_count() > 0, 30)
            for raw_hub, raw in zip(hub, fly, strict=True):  # the hub first: corrected
                hub_pub.publish(raw_hub)
                time.sleep(0.0005)
                fly_pub.publish(raw)
                time.sleep(0.0015)
            ros.spin_until(lambda: len(outs) >= N and len(uncs) >= N, 30)
            ros.spin_for(0.5)
        finally:
            log = "".join(early) + dds.stop(node)
    assert node.returncode == 0 and "Traceback" not in log, log[-3000:]
    assert "estimator_mode observer" in log, log[-3000:]
    assert len(outs) == N and len(uncs) == N, (len(outs), len(uncs), log[-2000:])
    assert uncs[0].name == list(UNCERTAINTY_JOINTS)
    got_ns = [m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec for m in uncs]
    assert got_ns == ns.tolist()
    assert all(m.position[0] > 0 and np.isfinite(m.velocity[4]) for m in uncs[1:])
    values = {kv.key: kv.value for a in diags for st in a.status for kv in st.values}
    assert values["estimator_mode"] == "observer"
    assert int(values["observer_samples_corrected"]) > N // 2, values  # scheduling may race
    bags = sorted(rec.iterdir())
    assert len(bags) == 1
    assert read_driveline(bags[0]).frames.shape[0] == N
    unc = read_uncertainty(bags[0])
    assert unc is not None and unc[0].tolist() == ns.tolist()
    from powertrain_sim.bag import read_hub

    recorded_hub = read_hub(bags[0])
    assert recorded_hub is not None and recorded_hub.stamps_ns.size == N


@pytest.mark.dds
def test_bad_estimator_mode_one_line_and_managed_configure_fails(compiled) -> None:
    from . import dds
    from .test_managed import NODE, Lifecycle, T

    with dds.session("lifecycle_client") as ros:
        for arg, why in (("estimator_mode:=kalman",
                          "estimator_mode must be one of ('open_loop', 'observer'), got 'kalman'"),):
            out = ros.run("node", "--ros-args", "-p", arg, "-p", "record_dir:=''", timeout=90)
            assert out.returncode == 2, out.stdout + out.stderr
            lines = (out.stdout + out.stderr).strip().splitlines()
            assert lines == [f"driveline_estimator: error: {why}"], lines
        out = ros.run("node", "--ros-args", "-p", "estimator_mode:=observer", "-p", "model:=2dof",
                      "-p", "record_dir:=''", timeout=90)
        assert out.returncode == 2 and (out.stdout + out.stderr).strip().splitlines() == [
            "driveline_estimator: error: estimator_mode observer needs model 4dof, got model "
            "'2dof'"], out.stdout + out.stderr
        node = ros.spawn("node", "--managed", "--ros-args", "-p", "estimator_mode:=kalman",
                         "-p", "record_dir:=''")
        early = dds.wait_for_line(node, "ready", dds.READY_S)
        lc = None
        try:
            lc = Lifecycle(ros)
            assert lc.transition(T.TRANSITION_CONFIGURE) is False
            assert lc.state() == "unconfigured"
            assert lc.set_param("estimator_mode", "observer").successful
            assert lc.transition(T.TRANSITION_CONFIGURE)
            refused = lc.set_param("estimator_mode", "open_loop")
            assert not refused.successful and "fixed while the node is configured" in refused.reason
        finally:
            log = "".join(early) + dds.stop(node)
            if lc is not None:
                lc.close()
    assert node.returncode == 0 and "Traceback" not in log, log[-3000:]
    failed = [ln for ln in log.splitlines() if "configure failed" in ln]
    assert len(failed) == 1 and "estimator_mode must be one of" in failed[0], (NODE, log[-3000:])
