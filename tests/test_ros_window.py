"""The windowed metrics, episodes and orders of the live node over real DDS: the
``~/reset_metrics`` service with a real client, episodes on driveline/events, the orders topic."""

from __future__ import annotations

from pathlib import Path

import pytest

rclpy = pytest.importorskip("rclpy")
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_srvs.srv import Trigger  # noqa: E402

from powertrain_sim.ros.node import EVENTS_QOS  # noqa: E402

from . import dds  # noqa: E402
from .conftest import ROOT  # noqa: E402

pytestmark = pytest.mark.dds
DEMO = ROOT / "bags" / "startup_demo"


def _values(msgs: list[DiagnosticArray]) -> dict[str, str]:
    st = [s for a in msgs for s in a.status if s.name.endswith("estimator")]
    return {kv.key: kv.value for kv in st[-1].values} if st else {}


def test_reset_metrics_service_episodes_and_orders(ros, tmp_path: Path) -> None:
    """A start-up replayed into the node: rattle episodes on driveline/events, order tracks
    on driveline/orders, windowed and since-start values in /diagnostics; a real Trigger
    client on ~/reset_metrics clears the window, the since-start values and the episodes."""
    diags: list[DiagnosticArray] = []
    events: list[DiagnosticStatus] = []
    orders: list[JointState] = []
    ros.node.create_subscription(DiagnosticArray, "/diagnostics", diags.append, 10)
    ev_sub = ros.node.create_subscription(DiagnosticStatus, "driveline/events", events.append,
                                          EVENTS_QOS)
    ros.node.create_subscription(JointState, "driveline/orders", orders.append, 100)
    client = ros.node.create_client(Trigger, "/driveline_estimator/reset_metrics")
    node = ros.spawn("node", "--ros-args", "-p", "record_dir:=''", "-p", "diagnostics_period_s:=0.2")
    try:
        dds.wait_for_line(node, "ready", dds.READY_S)
        assert ros.spin_until(lambda: ev_sub.get_publisher_count() > 0 and client.service_is_ready(),
                              30.0)
        replay = ros.run("replay", str(DEMO), "--wait-for-subscribers", "60")
        assert replay.returncode == 0, replay.stdout + replay.stderr
        ros.spin_until(lambda: any(e.name.endswith("rattle episode end") for e in events), 10.0)
        ros.spin_for(0.5)
        before = _values(diags)
        assert float(before["theta01_dot_pp_rpm"]) > 0 and "rattle_23_since_start_pct" in before
        assert float(before["theta01_dot_pp_since_start_rpm"]) >= float(before["theta01_dot_pp_rpm"])
        assert before["metrics_window_s"] == "1.5" and "order_2_rpm" in before
        kinds = [e.name.split(": ", 1)[1] for e in events]
        assert "start-up" in kinds and "rattle episode start" in kinds, kinds
        ep = next(e for e in events if e.name.endswith("rattle episode start"))
        vals = {kv.key: kv.value for kv in ep.values}
        assert vals["pair"] in ("23", "34") and vals["dominant_order"] in (
            "order_2", "order_4", "order_6", "clutch_band")
        assert len(orders) > 10 and list(orders[0].name) == ["order_2", "order_4", "order_6",
                                                              "clutch_band"]
        future = client.call_async(Trigger.Request())
        assert ros.spin_until(future.done, 10.0)
        assert future.result().success
        n = len(diags)
        assert ros.spin_until(lambda: len(diags) > n + 1, 5.0)
        after = _values(diags)
        assert after["theta01_dot_pp_rpm"] == "0.00" and after["rattle_23_pct"] == "0.00"
        assert "rattle_23_since_start_pct" not in after
        assert after["rattle_episode_23"] == after["rattle_episode_34"] == "none"
    finally:
        log = dds.stop(node)
    assert "metrics reset" in log
