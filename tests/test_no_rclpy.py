"""The physics core imports and runs with rclpy unavailable; only ros/ and the DDS
benchmarks (bench/node.py, bench/lifecycle.py) import rclpy."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import powertrain_sim

CODE = """
import sys
sys.modules['rclpy'] = None  # any 'import rclpy' now raises ImportError
import powertrain_sim, powertrain_sim.estimator, powertrain_sim.cli, powertrain_sim.bench
import powertrain_sim.bench.stepper, powertrain_sim.bench.estimate, powertrain_sim.bench.analyze
import powertrain_sim.io, powertrain_sim.io.export, powertrain_sim.io.mdf, powertrain_sim.io.csv
from powertrain_sim.params import load_params
from powertrain_sim.estimator import Estimator
from powertrain_sim.signals import startup_trace
from powertrain_sim.study.vehicle import identify
tr = startup_trace(duration_s=0.2)
e = Estimator(load_params())
e.push(tr.t, tr.omega0)
assert e.window_metrics().n == 1 + 25 * (tr.t.size - 1)  # every substep end (40 us)
import powertrain_sim.bench.stepper as stepper
stepper.run_bench = lambda params, **kw: {"stubbed": 1}  # the CLI path of bench stepper only
assert powertrain_sim.cli.main(["bench", "stepper", "--json"]) == 0
assert not any(m.startswith(('rclpy', 'rosidl', 'rosbag')) for m in sys.modules if sys.modules[m])
print('ok')
"""


def _imports_rclpy(path: Path) -> bool:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    names = [a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names]
    names += [n.module or "" for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) and not n.level]
    return any(m.split(".")[0] == "rclpy" for m in names)


def test_only_ros_and_the_dds_benches_import_rclpy() -> None:
    pkg = Path(powertrain_sim.__file__).parent
    importers = {p.relative_to(pkg).as_posix() for p in pkg.rglob("*.py") if _imports_rclpy(p)}
    assert importers, "the scan finds nothing: it is broken"
    assert {p for p in importers if not p.startswith("ros/")} <= {"bench/node.py", "bench/lifecycle.py"}
    assert "bench/node.py" in importers


def test_core_without_rclpy() -> None:
    proc = subprocess.run([sys.executable, "-c", CODE], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip().endswith("ok")
