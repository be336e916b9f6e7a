"""The physics core imports and runs with rclpy unavailable."""

from __future__ import annotations

import subprocess
import sys

CODE = """
import sys
sys.modules['rclpy'] = None  # any 'import rclpy' now raises ImportError
import powertrain_sim, powertrain_sim.estimator, powertrain_sim.cli, powertrain_sim.bench
from powertrain_sim.params import load_params
from powertrain_sim.estimator import Estimator
from powertrain_sim.signals import startup_trace
from powertrain_sim.study import identify
tr = startup_trace(duration_s=0.2)
e = Estimator(load_params())
e.push(tr.t, tr.omega0)
assert e.window_metrics().n == 1 + 25 * (tr.t.size - 1)  # every substep end (40 us)
assert not any(m.startswith(('rclpy', 'rosidl', 'rosbag')) for m in sys.modules if sys.modules[m])
print('ok')
"""


def test_core_without_rclpy() -> None:
    proc = subprocess.run([sys.executable, "-c", CODE], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "ok"
