"""The command line as a user calls it (subprocesses, JSON out)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from powertrain_sim.params import FIELDS


def run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "powertrain_sim", *args],
                          capture_output=True, text=True, timeout=600)


def test_eig_json() -> None:
    out = json.loads(run("eig", "--json").stdout)
    assert out["stage_I"] == pytest.approx([12, 446, 2172, 2515], rel=0.01)
    assert out["stage_II_d"] == pytest.approx([52, 460, 2172, 2515], rel=0.01)
    assert len(out["eigenvectors"]["stage_I"]) == 4 and len(out["eigenvectors"]["stage_I"][0]) == 5


def test_params_json_flat_si() -> None:
    out = json.loads(run("params", "--json").stdout)
    assert set(out) == set(FIELDS) and out.pop("mesh_damping") == "always"
    assert all(isinstance(v, float) for v in out.values())


@pytest.mark.parametrize("model", ["4dof", "2dof"])
def test_simulate_json(model: str) -> None:
    out = json.loads(run("simulate", "--model", model, "--json").stdout)
    for k in ("theta01_dot_max_rpm", "theta01_dot_min_rpm", "theta01_dot_pp_rpm", "t_max_s",
              "rattle_23_pct", "rattle_34_pct", "wall_s"):
        assert isinstance(out[k], float), k
    assert out["theta01_dot_pp_rpm"] == pytest.approx(
        out["theta01_dot_max_rpm"] - out["theta01_dot_min_rpm"])
    # the nature of the paper's start-up: clutch mode excited near the 12 Hz crossing
    assert 0.3 < out["t_max_s"] < 0.6 and out["theta01_dot_pp_rpm"] > 200
    if model == "4dof":
        assert out["rattle_23_pct"] > 5 and out["rattle_34_pct"] > 5
    else:
        assert out["rattle_23_pct"] == 0.0  # rigid gearbox: no backlash


def test_simulate_csv_and_table(tmp_path: Path) -> None:
    path = tmp_path / "in.csv"
    path.write_text("t_s,omega0_rpm\n" + "\n".join(f"{i * 1e-3},{800 + 30 * (i % 7)}"
                                                  for i in range(500)))
    proc = run("simulate", "--input", str(path))
    assert proc.returncode == 0 and "paper exp." in proc.stdout


@pytest.mark.parametrize(
    "args",
    [("simulate", "--input", "nonexistent.csv"), ("simulate", "--window", "9", "10"),
     ("simulate", "--rate-hz", "-5"), ("eig", "--config", "/nonexistent.yaml")],
)
def test_bad_arguments_one_line(args: tuple[str, ...]) -> None:
    proc = run(*args)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    last = proc.stderr.strip().splitlines()[-1]
    assert last.startswith("powertrain-sim") and "error:" in last


def test_bench_prints_its_figures() -> None:
    out = json.loads(run("bench", "--duration", "2", "--json").stdout)
    assert out["real_time_factor"] > 0 and out["speedup_vs_scipy"] > 0
    assert out["stepper_meets_bar"] is True


def test_bench_estimate_prints_its_figures() -> None:
    out = json.loads(run("bench", "--estimate", "--duration", "3", "--json").stdout)
    assert out["estimate_real_time_factor"] > 0 and out["messages_written"] == 7 * 3001
