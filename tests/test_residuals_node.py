"""Residuals of a measured hub speed in the live session and the node over real DDS:
driveline/residuals published and recorded, /diagnostics WARN for a wrong config."""

from __future__ import annotations

from pathlib import Path

import pytest

from powertrain_sim.bag import read_flywheel, read_hub
from powertrain_sim.live.monitor import WARN, Monitor, Thresholds
from powertrain_sim.params import load_params
from powertrain_sim.resources import bundled_bag
from powertrain_sim.sensors import ToothSensor
from powertrain_sim.truth import synth_vehicle_bag

TRUTH = bundled_bag("truth_a") / "truth.yaml"
ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def fine_bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("truth") / "fine"
    synth_vehicle_bag(load_params(TRUTH), out, ToothSensor(2000), duration_s=1.0)
    return out


@pytest.fixture(scope="module")
def wrong_config(tmp_path_factory: pytest.TempPathFactory) -> Path:
    p = load_params(ROOT / "config" / "truck_4dof.yaml")
    text = (ROOT / "config" / "truck_4dof.yaml").read_text()
    path = tmp_path_factory.mktemp("cfg") / "wrong.yaml"
    path.write_text(text.replace(f"K_I: {p.K_I:g}", f"K_I: {2 * p.K_I:g}"))
    assert abs(load_params(path).K_I - 2 * p.K_I) < 1e-3 * p.K_I
    return path


#: the rattle and pp levels out of the way: the residual alone decides
QUIET = dict(pp_warn_rpm=1e5, pp_error_rpm=1e5, rattle_warn_pct=1e3, rattle_error_pct=1e3)
QUIET_ARGS = [a for k, v in QUIET.items() for a in ("-p", f"{k}:={v:g}")]


def _monitor_levels(bag: Path, config: Path) -> tuple[list[tuple[int, str]], float]:
    """Sample by sample as the node steps: the statuses /diagnostics would report and the
    largest windowed residual rms."""
    mon = Monitor(load_params(config), Thresholds(**QUIET, residual_warn_rad_s=8.0),
                  clock=lambda: 0.0)
    fly, hub = read_flywheel(bag), read_hub(bag)
    assert hub is not None
    levels, worst = [], 0.0
    for i in range(fly.stamps_ns.size):
        mon.push_ns(fly.stamps_ns[i:i + 1], fly.omega0[i:i + 1])
        res = mon.push_hub_ns(hub.stamps_ns[i:i + 1], hub.omega0[i:i + 1])
        if res.size:
            worst = max(worst, float(res.rms.max()))
        if i % 100 == 0:
            st = mon.status()
            levels.append((st.level, st.message))
    return levels, worst


def test_monitor_warns_for_a_wrong_config_only(fine_bag: Path, wrong_config: Path) -> None:
    levels, worst = _monitor_levels(fine_bag, TRUTH)
    assert worst < 8.0 and all(level == 0 for level, _ in levels), (worst, levels)
    levels, worst = _monitor_levels(fine_bag, wrong_config)
    assert worst > 8.0, worst
    assert any(level == WARN and "hub speed residual" in m for level, m in levels), levels


@pytest.mark.dds
def test_node_publishes_residuals_and_warns(fine_bag: Path, wrong_config: Path,
                                            tmp_path: Path) -> None:
    pytest.importorskip("rclpy")
    from diagnostic_msgs.msg import DiagnosticArray
    from sensor_msgs.msg import JointState

    from powertrain_sim.outputs import read_residuals

    from . import dds

    rec = tmp_path / "rec"
    with dds.session() as ros:
        diags: list[DiagnosticArray] = []
        residuals: list[JointState] = []
        ros.node.create_subscription(DiagnosticArray, "/diagnostics", diags.append, 1000)
        node = ros.spawn("node", "--ros-args", "-p", f"config:={wrong_config}", "-p",
                         f"record_dir:={rec}", "-p", "diagnostics_period_s:=0.1", "-p",
                         "residual_warn_rad_s:=8.0", "-p", "input_qos:=reliable", *QUIET_ARGS)
        try:
            dds.wait_for_line(node, "ready", dds.READY_S)
            # both outputs matched before the input starts: the WARN lasts only while the
            # 1 s replay streams (then the input is stale), and "ready" says nothing of
            # discovery (under load a late match missed the WARN)
            rsub = ros.node.create_subscription(JointState, "driveline/residuals",
                                                residuals.append, 5000)
            assert ros.spin_until(lambda: bool(diags) and rsub.get_publisher_count() > 0,
                                  90.0), "outputs never matched"
            replay = ros.run("replay", str(fine_bag), "--topics", "/flywheel/joint_states",
                             "/clutch_hub/joint_states", "--reliable",  # every sample: 1001 below
                             "--wait-for-subscribers", "60")
            assert replay.returncode == 0, replay.stdout + replay.stderr

            def warned() -> bool:
                return any(s.level == bytes([WARN]) and "residual" in s.message
                           for a in diags for s in a.status)

            ros.spin_until(lambda: warned() and len(residuals) > 500, 30.0)
        finally:
            log = dds.stop(node)
    assert warned(), log[-2000:]
    assert len(residuals) > 500, (len(residuals), log[-2000:])
    assert residuals[0].name == ["clutch_hub_residual", "clutch_hub_residual_rms"]
    bags = sorted(rec.iterdir())
    assert len(bags) == 1
    recorded = read_residuals(bags[0])  # all of them (a reliable depth-10 publisher drops
    assert recorded is not None and recorded.size == 1001  # for a reader that did not spin)
    assert recorded.rms.max() > 8.0
    assert read_hub(bags[0]) is not None
