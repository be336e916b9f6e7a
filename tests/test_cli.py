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
    out = json.loads(run("bench", "stepper", "--duration", "0.5", "--repeats", "1", "--json").stdout)
    assert out["real_time_factor"] > 0 and out["speedup_vs_scipy"] > 0
    assert out["stepper_meets_bar"] is True


def test_bench_estimate_prints_its_figures() -> None:
    out = json.loads(run("bench", "estimate", "--duration", "3", "--json").stdout)
    # seven topics per sample, and the order tracks at 15.6 Hz (45 columns in 3 s)
    assert out["estimate_real_time_factor"] > 0 and out["messages_written"] == 7 * 3001 + 45


def test_bench_analyze_prints_its_figures() -> None:
    out = json.loads(run("bench", "analyze", "--duration", "2", "--json").stdout)
    assert out["analyze_wall_s"] > 0 and out["input_duration_s"] == 2.0
    assert out["analyze_whole_window_s"] == [0.0, 2.0]


def in_process(argv: list[str]) -> int:
    """cli.main, with pytest's signal handlers given back (main installs the interrupt flag)."""
    import signal

    from powertrain_sim import cli, interrupt

    saved = {s: signal.getsignal(s) for s in interrupt.SIGNALS}
    try:
        return cli.main(argv)
    finally:
        interrupt.reset()
        for s, h in saved.items():
            signal.signal(s, h)


def help_of(capsys: pytest.CaptureFixture[str], *argv: str) -> str:
    from powertrain_sim.cli import build_parser

    with pytest.raises(SystemExit):
        build_parser().parse_args([*argv, "--help"])
    return " ".join(capsys.readouterr().out.split())


@pytest.mark.parametrize("name", ["stepper", "estimate", "analyze", "fleet"])
def test_bench_subcommand_calls_its_module(name: str, monkeypatch: pytest.MonkeyPatch,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    """An omitted --duration is not passed (the function's own default applies), and --help
    shows that default, the module's DURATION_S."""
    import importlib

    from powertrain_sim.cli.bench import BENCHMARKS
    from powertrain_sim.params import DrivelineParams

    mod = importlib.import_module(f"powertrain_sim.bench.{name}")
    (b,) = [b for b in BENCHMARKS if b.name == name]
    calls: list[tuple] = []
    monkeypatch.setattr(mod, b.function, lambda *a, **k: calls.append((a, k)) or {"figure": 1.5})
    assert f"(default {mod.DURATION_S:g})" in help_of(capsys, "bench", name)
    assert in_process(["bench", name, "--json"]) == 0
    assert json.loads(capsys.readouterr().out) == {"figure": 1.5}
    assert in_process(["bench", name, "--duration", "7"]) == 0
    assert capsys.readouterr().out.split() == ["figure", "1.5"]
    assert [k for _, k in calls] == [{}, {"duration_s": 7.0}]
    assert all(isinstance(a[0], DrivelineParams) for a, _ in calls)


def test_bench_node_options(monkeypatch: pytest.MonkeyPatch,
                            capsys: pytest.CaptureFixture[str]) -> None:
    from powertrain_sim.cli import bench

    got: list[tuple] = []

    def lib(module: str, name: str) -> object:  # instead of importing bench.node (rclpy)
        assert (module, name) == ("bench.node", "run_node_bench")
        return lambda *a, **k: got.append((a, k)) or {"latency_p99_ms_at_1kHz": 1.0}

    monkeypatch.setattr(bench, "lib", lib)
    argv = ["bench", "node", "--batch-period", "0.01", "--record", "--duration", "2", "--foxglove",
            "--orders", "both", "--observer", "--input", "sawtooth"]
    assert in_process(argv) == 0
    assert got == [((), {"seconds": 2.0, "batch_period_s": 0.01, "record": True,
                         "baseline": False, "foxglove": True, "orders": "both",
                         "observer": True, "input_kind": "sawtooth"})]
    assert capsys.readouterr().out.split() == ["latency_p99_ms_at_1kHz", "1.0"]


def test_help_shows_the_library_defaults(capsys: pytest.CaptureFixture[str]) -> None:
    from powertrain_sim.models.sdof import SdofParams
    from powertrain_sim.signals.spectra import StftSettings
    from powertrain_sim.study.sdof.hbm import HbmOptions

    sdof = help_of(capsys, "sdof")
    assert f"damping ratio >= 0 (sdof: < 1) (default {SdofParams(eta=1).zeta:g})" in sdof
    assert f"(N, default {HbmOptions().n_points})" in help_of(capsys, "hbm")
    assert f"STFT window (s, default {StftSettings().window_s:g})" in help_of(capsys, "analyze")


def test_entry_points() -> None:
    """``python -m powertrain_sim`` (and ``.cli``) and the console script's target, cli:main."""
    import tomllib

    from powertrain_sim import cli

    scripts = tomllib.loads((Path(cli.__file__).parents[3] / "pyproject.toml").read_text())
    assert scripts["project"]["scripts"]["powertrain-sim"] == "powertrain_sim.cli:main"
    proc = run("--version")
    assert proc.returncode == 0 and proc.stdout.startswith("powertrain-sim ")
    proc = subprocess.run([sys.executable, "-m", "powertrain_sim.cli", "--version"],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0 and proc.stdout.startswith("powertrain-sim ")


def test_node_help_lists_its_parameters(capsys: pytest.CaptureFixture[str]) -> None:
    pytest.importorskip("rclpy")
    from powertrain_sim.cli import main
    from powertrain_sim.ros.parameters import SPECS

    assert main(["node", "--help"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("usage: powertrain-sim node")
    assert all(f"  {name}" in out for name in SPECS)
