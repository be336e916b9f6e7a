"""An installed copy, not the checkout: a non-editable ``pip install`` of the project into a
folder, run from another working directory, finds its config and bundled bags as package
data. The DDS ``demo`` from an installed copy is a manual check (README, "Installed copy"):
it needs two processes talking over DDS, tests/test_ros.py runs it from the checkout."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from powertrain_sim.params import SECTIONS

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def installed(tmp_path_factory: pytest.TempPathFactory) -> dict[str, object]:
    """``pip install --no-deps --target DIR .`` (a wheel build, not editable); the project
    venv's interpreter supplies the dependencies, PYTHONPATH=DIR puts the copy first."""
    base = tmp_path_factory.mktemp("installed")
    target, cwd = base / "site", base / "elsewhere"
    cwd.mkdir()
    proc = subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "--no-deps",
                           "--target", str(target), str(ROOT)],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    env = {**os.environ, "PYTHONPATH": str(target)}
    return {"target": target, "cwd": cwd, "env": env}


def _run(inst: dict, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "powertrain_sim", *args], cwd=inst["cwd"],
                          env=inst["env"], capture_output=True, text=True, timeout=600)


def _py(inst: dict, code: str) -> str:
    proc = subprocess.run([sys.executable, "-c", code], cwd=inst["cwd"], env=inst["env"],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    return proc.stdout.strip()


def test_the_copy_runs_not_the_checkout(installed: dict) -> None:
    files = json.loads(_py(installed, (
        "import json, powertrain_sim, powertrain_sim.params as P, powertrain_sim.resources as R;"
        "print(json.dumps([powertrain_sim.__file__, str(P.DEFAULT_CONFIG), "
        "str(R.bundled_bag('startup_demo'))]))")))
    target = Path(installed["target"]).resolve()
    for f in files:
        assert Path(f).resolve().is_relative_to(target), f  # data from the copy, not src/
    assert all(Path(f).exists() for f in files)


def test_params_json_from_the_packaged_config(installed: dict) -> None:
    proc = _run(installed, "params", "--json")
    assert proc.returncode == 0, proc.stderr
    shipped = yaml.safe_load((ROOT / "config" / "truck_4dof.yaml").read_text())
    out = json.loads(proc.stdout)
    assert out["I1"] == pytest.approx(float(shipped["I1"]))
    assert set(shipped) - set(SECTIONS) <= set(out)  # every parameter; not the uncertainty


def test_synth_and_estimate_on_the_bundled_bag(installed: dict) -> None:
    bag = _py(installed, "from powertrain_sim.resources import bundled_bag; "
                         "print(bundled_bag('startup_demo'))")
    proc = _run(installed, "synth", "startup", "--out", "synth_bag", "--duration", "0.5")
    assert proc.returncode == 0, proc.stderr
    assert (Path(installed["cwd"]) / "synth_bag" / "metadata.yaml").exists()
    proc = _run(installed, "estimate", bag, "--out", "estimated", "--json")
    assert proc.returncode == 0, proc.stderr
    assert (Path(installed["cwd"]) / "estimated" / "metadata.yaml").exists()
    info = _run(installed, "bag", "info", "estimated")
    assert info.returncode == 0 and "/flywheel/joint_states" in info.stdout, info.stderr
    # nothing written next to the installed package
    data = Path(installed["target"]) / "powertrain_sim" / "data" / "bags"
    assert sorted(p.name for p in data.iterdir()) == ["shutdown_demo", "startup_demo", "truth_a",
                                                      "truth_b", "truth_c"]
    for name in ("truth_a", "truth_b", "truth_c"):  # the truth bags ship with their truth
        assert {p.name for p in (data / name).iterdir()} == {"metadata.yaml", f"{name}_0.mcap",
                                                             "truth.yaml"}


ESTIMATE = """
import json, sys, tempfile
from pathlib import Path
import powertrain_sim
from powertrain_sim.offline import estimate_bag
from powertrain_sim.params import load_params
from powertrain_sim.resources import bundled_bag
from powertrain_sim.warmup import cache_counts
with tempfile.TemporaryDirectory() as tmp:
    estimate_bag(bundled_bag("startup_demo"), Path(tmp) / "out", load_params())
print(json.dumps([powertrain_sim.__file__, *cache_counts(), "numba" in sys.modules]))
"""


def test_the_copy_loads_the_kernels_the_checkout_compiled(installed: dict,
                                                         ahead_of_time: Path) -> None:
    """The same source installed elsewhere uses the same numba cache entries (_jitcache
    names them by their path within the package): after the checkout's estimate on numba's
    JIT, the copy's loads every kernel and compiles none; and it finds the ahead-of-time
    kernels the checkout's warm-up built (no numba imported at all)."""
    runs = []
    checkout = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    for env in (checkout, installed["env"]):
        proc = subprocess.run([sys.executable, "-c", ESTIMATE], cwd=installed["cwd"],
                              env={**env, "POWERTRAIN_SIM_NO_AOT": "1"},
                              capture_output=True, text=True, timeout=600)
        assert proc.returncode == 0, proc.stderr[-2000:]
        runs.append(json.loads(proc.stdout))
    (src, compiled_src, loaded_src, _), (copy, compiled, loaded, _) = runs
    assert not Path(src).is_relative_to(installed["target"])
    assert Path(copy).is_relative_to(installed["target"])
    assert (compiled, loaded) == (0, compiled_src + loaded_src) and loaded > 0
    env = {k: v for k, v in installed["env"].items() if k != "POWERTRAIN_SIM_NO_AOT"}
    proc = subprocess.run([sys.executable, "-c", ESTIMATE], cwd=installed["cwd"], env=env,
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert json.loads(proc.stdout)[1:] == [0, 0, False]


def test_demo_default_output_is_relative_to_the_working_directory() -> None:
    from powertrain_sim.cli import build_parser

    args = build_parser().parse_args(["demo"])
    assert args.out == Path("bags/recordings") and not args.out.is_absolute()
    assert args.bag.name == "startup_demo" and (args.bag / "metadata.yaml").exists()


def test_node_config_resolves_cwd_then_package(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    pytest.importorskip("rclpy")
    from powertrain_sim.resources import config_path
    from powertrain_sim.ros.node import _resolve

    monkeypatch.chdir(tmp_path)
    assert _resolve("config/truck_4dof.yaml") == config_path("truck_4dof.yaml")
    assert _resolve("truck_4dof.yaml") == config_path("truck_4dof.yaml")
    (tmp_path / "config").mkdir()
    (tmp_path / "config" / "truck_4dof.yaml").write_text("I1: 1\n")
    assert _resolve("config/truck_4dof.yaml") == Path("config/truck_4dof.yaml")  # cwd first
    assert _resolve("missing.yaml") == Path("missing.yaml")  # the error names what was given
