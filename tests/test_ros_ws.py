"""ros_ws/: what can be checked without a full ROS 2 install (no launch, no ros2 CLI here).

The colcon build and the installed entry point run in tests/test_ros.py; here the package's
declared dependencies against what the code imports, and the launch file's logic.
"""

from __future__ import annotations

import ast
import importlib.util
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from .conftest import ROOT

PKG = ROOT / "ros_ws" / "src" / "powertrain_sim_ros"
LAUNCH = PKG / "launch" / "driveline_estimator.launch.py"


def _is_ros(module: str) -> bool:
    return (module in ("rclpy", "launch", "launch_ros", "ament_index_python")
            or module.endswith(("_msgs", "_srvs", "_interfaces")))


def _imports(files: list[Path]) -> set[str]:
    found: set[str] = set()
    for f in files:
        for node in ast.walk(ast.parse(f.read_text(), str(f))):
            if isinstance(node, ast.Import):
                found |= {a.name.split(".")[0] for a in node.names}
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                found.add(node.module.split(".")[0])
    return {m for m in found if _is_ros(m)}


def test_package_xml_depends_on_what_the_code_imports() -> None:
    """Every ROS package the node, replay, demo and the launch file import is an
    exec_depend, and every ROS exec_depend is imported."""
    code = [*(ROOT / "src" / "powertrain_sim").rglob("*.py"), *PKG.rglob("*.py")]
    imported = _imports(code)
    declared = {e.text for e in ET.parse(PKG / "package.xml").getroot().iter("exec_depend")}
    assert {"rclpy", "lifecycle_msgs", "launch", "launch_ros"} <= imported
    assert imported == {d for d in declared if d and _is_ros(d)}, (imported, declared)


def _launch_module():
    spec = importlib.util.spec_from_file_location("driveline_estimator_launch", LAUNCH)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)  # imports launch only when the description is generated
    return mod


def test_launch_file_options() -> None:
    mod = _launch_module()
    assert callable(mod.generate_launch_description)
    plain = mod.node_options({}, "/share")
    assert plain["executable"] == "driveline_estimator" and plain["namespace"] == ""
    assert plain["parameters"] == ["/share/config/driveline_estimator.yaml"]  # no foxglove_port
    assert plain["remappings"] == [] and plain["name"] == "driveline_estimator"
    managed = mod.node_options({"managed": "true", "namespace": "truck", "foxglove_port": "8765",
                                "flywheel_topic": "/ecu/flywheel", "params_file": "/p.yaml",
                                "remaps": "/diagnostics:=/truck/diagnostics", "use_sim_time": "True"},
                               "/share")
    assert managed["executable"] == "driveline_estimator_managed" and managed["namespace"] == "truck"
    assert managed["parameters"] == ["/p.yaml", {"use_sim_time": True, "foxglove_port": 8765}]
    assert managed["remappings"] == [("flywheel/joint_states", "/ecu/flywheel"),
                                     ("/diagnostics", "/truck/diagnostics")]
    for bad, why in (({"foxglove_port": "ws"}, "foxglove_port must be an integer"),
                     ({"foxglove_port": "70000"}, "foxglove_port must lie in"),
                     ({"remaps": "a:=b c"}, "'c' is not OLD:=NEW")):
        with pytest.raises(ValueError, match=why):
            mod.node_options(bad, "/share")
    # every option node_options reads is a declared launch argument
    assert set(mod.ARGUMENTS) >= {"params_file", "namespace", "flywheel_topic", "remaps",
                                  "use_sim_time", "managed", "autostart", "foxglove_port"}


def test_launch_file_generates_a_description() -> None:
    """Needs launch and launch_ros (a full ROS 2 install: no PyPI wheels of them exist)."""
    pytest.importorskip("launch_ros")
    from launch import LaunchDescription

    assert isinstance(_launch_module().generate_launch_description(), LaunchDescription)
