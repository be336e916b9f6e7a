"""`powertrain-sim demo`, the main job (`make demo`), end to end over real DDS."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

pytest.importorskip("rclpy")

from powertrain_sim.bag import bag_summary
from powertrain_sim.paper import TABLE2

pytestmark = pytest.mark.dds


def test_demo_prints_the_startup_event_and_leaves_a_finished_recording(tmp_path: Path,
                                                                        ros) -> None:
    """Node, replay of the bundled start-up and recording: exit 0, the start-up event's
    Table 2 figures (the node's other events, rattle episodes with their dominant order as
    text, only counted), and the recording it names reads as a finished bag."""
    proc = ros.run("demo", "--out", str(tmp_path / "rec"), timeout=900)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "Traceback" not in proc.stderr
    out = proc.stdout
    assert "start-up event summary" in out, out
    figures = {m.group(1): float(m.group(2)) for m in
               re.finditer(r"^\s+(\w+)\s+(-?[\d.]+)\s+paper:", out, re.MULTILINE)}
    assert set(figures) == set(TABLE2["experiment"]) & {
        "theta01_dot_max_rpm", "theta01_dot_min_rpm", "theta01_dot_pp_rpm", "t_max_s"}
    # the bundled start-up's figures, not placeholders: a peak-to-peak of hundreds of rpm,
    # the sum of the extremes, and the peak within the first second
    assert figures["theta01_dot_pp_rpm"] > 200.0
    assert figures["theta01_dot_pp_rpm"] == pytest.approx(
        figures["theta01_dot_max_rpm"] - figures["theta01_dot_min_rpm"], abs=0.002)
    assert 0.0 < figures["t_max_s"] < 1.0
    bag = re.search(r"recorded bag: (\S+)", out)
    assert bag is not None, out
    info = bag_summary(bag.group(1))
    assert {t["topic"] for t in info["topics"]} >= {"/flywheel/joint_states",
                                                      "/driveline/clutch", "/driveline/events"}
