"""Parameter sweep (Fig. 6) and 4DOF against 2DOF (Fig. 7), on short runs."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from powertrain_sim.estimator import Estimator
from powertrain_sim.signals import startup_trace, transient_metrics
from powertrain_sim.study.vehicle.sweep4dof import compare, sweep

WINDOW = (0.0, 1.5)


@pytest.fixture(scope="module")
def trace():
    return startup_trace(duration_s=1.5)


def test_sweep_reproduces_the_base_and_damping_lowers_the_swing(params, trace) -> None:
    res = sweep(params, "C01", [0.5, 1.0, 50.0], trace, WINDOW)
    base = transient_metrics(Estimator(params).push(trace.t, trace.omega0).frames, params.b, WINDOW)
    assert res.metrics[1] == base  # factor 1 is the base set, run in another process
    # 50x the clutch damping (zeta ~ 2.5 in stage I) holds dtheta01 far below the base swing
    assert res.metrics[2].theta01_dot_pp < 0.5 * base.theta01_dot_pp
    pp, r23 = res.column("theta01_dot_pp"), res.column("rattle_23")
    assert res.correlation == pytest.approx(np.corrcoef(pp, r23)[0, 1])
    j = res.to_json()
    assert [c["value"] for c in j["cases"]] == pytest.approx([0.5 * params.C01, params.C01,
                                                               50 * params.C01])


def test_compare_2dof_keeps_the_clutch_response(params, trace) -> None:
    res = compare(params, trace, WINDOW)
    a, b = res.metrics["4dof"], res.metrics["2dof"]
    assert b.rattle_23 == b.rattle_34 == 0.0  # no backlash in Eq. (10)
    corr, rms = res.dtheta01_agreement((0.0, 0.45))  # up to the first large swing
    assert corr > 0.98 and rms < 0.05 * a.theta01_dot_pp * 60 / (2 * np.pi)
    assert b.theta01_dot_pp == pytest.approx(a.theta01_dot_pp, rel=0.15)
    assert b.t_max == pytest.approx(a.t_max, abs=0.02)
    j = res.to_json()
    assert j["difference_2dof_minus_4dof"]["theta01_dot_pp_rpm"] == pytest.approx(
        j["2dof"]["theta01_dot_pp_rpm"] - j["4dof"]["theta01_dot_pp_rpm"])


def run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "powertrain_sim", *args],
                          capture_output=True, text=True, timeout=600)


def test_cli_sweep_writes_fig6(tmp_path: Path) -> None:
    proc = run("sweep", "--param", "K_I", "--factor", "0", "2", "--steps", "3",
               "--window", "0", "0.6", "--out", str(tmp_path), "--json")
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert [c["factor"] for c in out["cases"]] == [0.0, 1.0, 2.0]
    assert (tmp_path / "sweep.png").read_bytes()[:4] == b"\x89PNG"
    assert json.loads((tmp_path / "sweep.json").read_text())["param"] == "K_I"


@pytest.mark.parametrize("args", [("--param", "nope"), ("--param", "K12"),  # factor 0: K12 > 0
                                  ("--param", "K_I", "--steps", "1")])
def test_cli_sweep_bad_input_one_line(tmp_path: Path, args: tuple[str, ...]) -> None:
    proc = run("sweep", *args, "--out", str(tmp_path))
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert proc.stderr.strip().splitlines()[-1].startswith("powertrain-sim: error: ")
