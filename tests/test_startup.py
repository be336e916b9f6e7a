"""Start-up (issue 17): what a command imports, the warm-up that fills numba's cache, the
BLAS probe that no longer imports scipy.linalg, and the start-up benchmark's CLI.

Each check runs in a fresh interpreter (what a process imports is the behaviour under
test); no timing is asserted (`powertrain-sim bench startup` measures it).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from importlib.metadata import version
from pathlib import Path

import pytest

from powertrain_sim.resources import bundled_bag

HEAVY = ("numba", "scipy", "matplotlib", "rclpy", "numpy", "mcap", "rosbags", "llvmlite")

AFTER = """
import json, sys
from powertrain_sim.cli import main
try:
    status = main({argv!r})
except SystemExit as exc:  # --help, --version: argparse exits
    status = exc.code
sys.stdout.flush()
heavy = sorted({{m.split('.')[0] for m in sys.modules}} & set({heavy!r}))
print(json.dumps({{"status": status, "heavy": heavy}}), file=sys.stderr)
"""


def _cli(argv: list[str], env: dict[str, str] | None = None) -> tuple[str, dict]:
    proc = subprocess.run([sys.executable, "-c", AFTER.format(argv=argv, heavy=HEAVY)],
                          capture_output=True, text=True, timeout=300, env=env)
    return proc.stdout, json.loads(proc.stderr.strip().splitlines()[-1])


@pytest.mark.parametrize("argv", [["--help"], ["params", "--json"], ["params"], ["--version"],
                                  ["bench", "--help"], ["estimate", "no_such_bag", "--out",
                                                        "x", "--bad-flag"]])
def test_the_parser_and_params_import_nothing_heavy(argv: list[str]) -> None:
    """--help, params and a usage error import none of numba, scipy, matplotlib, rclpy,
    numpy, the bag libraries: the parser is built without the commands' machinery."""
    out, after = _cli(argv)
    assert after["heavy"] == []
    assert after["status"] == (2 if "--bad-flag" in argv else 0)
    if argv == ["params", "--json"]:
        from powertrain_sim.params import load_params

        assert json.loads(out) == load_params().to_dict()
    if argv == ["--version"]:
        assert out.strip() == f"powertrain-sim {version('powertrain_sim')}"
    if argv == ["--help"]:
        assert "warmup" in out and "estimate" in out


def test_a_subcommands_help_still_shows_library_defaults() -> None:
    """estimate --help imports the library for its defaults (shown as before)."""
    out, after = _cli(["estimate", "--help"])
    assert after["status"] == 0
    assert "default /flywheel/joint_states" in " ".join(out.split())


def test_estimate_imports_neither_scipy_signal_nor_linalg(tmp_path: Path) -> None:
    """estimate (with its order tracker) runs without scipy.signal (~1 s of import) and
    scipy.linalg; on numba's JIT (no ahead-of-time kernels: test_jit.py has those) only
    numba's own bare ``import scipy`` remains. No plotting, no ROS, and on an MCAP bag no
    rosbags (bag/reader.py ``fast_connections``)."""
    code = AFTER.replace("heavy = sorted(", "heavy = sorted(m for m in sys.modules if m in "
                         "('scipy.signal', 'scipy.linalg', 'scipy.stats')) + sorted(")
    argv = ["estimate", str(bundled_bag("startup_demo")), "--out", str(tmp_path / "o"), "--json"]
    proc = subprocess.run([sys.executable, "-c", code.format(argv=argv, heavy=HEAVY)],
                          capture_output=True, text=True, timeout=600,
                          env={**os.environ, "POWERTRAIN_SIM_NO_AOT": "1"})
    after = json.loads(proc.stderr.strip().splitlines()[-1])
    assert after["status"] == 0
    assert after["heavy"] == ["llvmlite", "mcap", "numba", "numpy", "scipy"]  # no rosbags


PROBE = """
import sys
import numpy as np
from powertrain_sim.estimator import Estimator
from powertrain_sim.params import load_params
Estimator(load_params()).push(np.arange(3) * 1e-3, np.full(3, 80.0))
from numba.np import arraymath
print(int('scipy.linalg' in sys.modules), int(arraymath._HAVE_BLAS))
from numba import njit
@njit
def dot(a, b):
    return np.dot(a, b)
a = np.arange(6.0).reshape(2, 3)
print(float(np.abs(dot(a, a.T) - a @ a.T).max()))
"""


def test_kernels_load_without_scipy_linalg_and_blas_still_works() -> None:
    """The estimator's path loads numba without scipy.linalg (the BLAS probe finds
    cython_blas alone), numba still sees BLAS, and a compiled np.dot (BLAS through that
    module) gives numpy's result."""
    proc = subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True,
                          timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    first, second = proc.stdout.split("\n")[:2]
    assert first.split() == ["0", "1"]
    assert float(second) == 0.0


SECOND = """
import json, tempfile
from pathlib import Path
from powertrain_sim.params import load_params
from powertrain_sim.offline import estimate_bag
from powertrain_sim.warmup import cache_counts, warm_live
p = load_params()
warm_live(p)
with tempfile.TemporaryDirectory() as tmp:
    estimate_bag({bag!r}, Path(tmp) / "out", p)
from powertrain_sim.observe import Observer
from powertrain_sim.signals import startup_trace
tr = startup_trace(duration_s=0.2)
Observer(p).push(tr.t, tr.omega0, 0.98 * tr.omega0)
from powertrain_sim.integrate import Stepper
assert not tr.omega0.flags.writeable  # a read-only trace: no version of its own
for model in ("4dof", "2dof"):
    Stepper(p, model=model).step(tr.t, tr.omega0)
print(json.dumps(cache_counts()))
"""


def test_after_warmup_a_later_process_compiles_nothing() -> None:
    """In the cache ``make`` filled at the installation (``powertrain-sim warmup``; here run
    again, so that the test also holds in a checkout edited since), a second process runs
    the node's warm-up, an estimate of the bundled bag, the observer and both models
    stepping a read-only trace with every kernel loaded from the cache, none compiled; a
    third warm-up compiles nothing either."""
    cmd = [sys.executable, "-m", "powertrain_sim", "warmup", "--json"]
    first = subprocess.run(cmd, capture_output=True, text=True, timeout=1800)
    assert first.returncode == 0, first.stderr[-2000:]
    done = json.loads(first.stdout)
    assert done["complete"] and done["compiled"] + done["loaded_from_cache"] > 0
    cache = Path(done["cache_dir"])
    assert cache.name and any(cache.rglob("*.nbi"))  # the folder _jitcache names
    code = SECOND.format(bag=str(bundled_bag("startup_demo")))
    second = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            timeout=600)
    assert second.returncode == 0, second.stderr[-2000:]
    compiled, loaded = json.loads(second.stdout)
    assert (compiled, loaded > 0) == (0, True)
    again = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert json.loads(again.stdout)["compiled"] == 0


SMALL = """
import json
from powertrain_sim.integrate.reference import exact_reference
from powertrain_sim.params import load_params
from powertrain_sim.signals import startup_trace
from powertrain_sim.warmup import cache_counts
tr = startup_trace(duration_s=0.01)
exact_reference(load_params(), tr.t[:3], tr.omega0[:3])
print(json.dumps(cache_counts()))
"""


def test_an_empty_cache_is_filled_then_used(tmp_path: Path) -> None:
    """In an empty NUMBA_CACHE_DIR of the user's, the warm-up's smallest part (the exact
    reference's two record kernels, ~1 s) compiles and writes the cache; a second process
    loads from it.
    (The whole warm-up compiles ~90 s: ``make`` pays it once, at the installation.)"""
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "cache")}
    runs = [subprocess.run([sys.executable, "-c", SMALL], capture_output=True, text=True,
                           timeout=600, env=env) for _ in range(2)]
    assert all(r.returncode == 0 for r in runs), [r.stderr[-2000:] for r in runs]
    (c1, l1), (c2, l2) = (json.loads(r.stdout) for r in runs)
    assert c1 > 0 and l1 == 0 and any((tmp_path / "cache").rglob("*.nbi"))
    # a folder of the user's keeps numba's own naming (the absolute path's hash), which
    # tells one copy of the source from another
    assert not any(p.name.startswith("powertrain_sim") for p in (tmp_path / "cache").iterdir())
    assert c2 == 0 and 0 < l2 <= c1


def test_bench_startup_options(monkeypatch: pytest.MonkeyPatch,
                               capsys: pytest.CaptureFixture[str]) -> None:
    from powertrain_sim.bench import startup
    from powertrain_sim.cli import main

    calls: list[dict] = []
    monkeypatch.setattr(startup, "run_startup_bench", lambda **k: calls.append(k) or {"x": 1})
    assert main(["bench", "startup", "--json"]) == 0
    assert json.loads(capsys.readouterr().out) == {"x": 1}
    assert main(["bench", "startup", "--duration", "30", "--repeats", "2", "--cold"]) == 0
    assert capsys.readouterr().out.split() == ["x", "1"]
    assert calls == [{"cold": False}, {"duration_s": 30.0, "repeats": 2, "cold": True}]
    assert main(["bench", "startup", "--repeats", "0"]) == 2
    assert "--repeats" in capsys.readouterr().err


def test_bench_startup_measures_whole_commands(monkeypatch: pytest.MonkeyPatch) -> None:
    """A short real run: every case timed as a new process, the real-time factor is the
    input's duration over the median wall-clock, the goals are reported."""
    from powertrain_sim.bench import startup

    monkeypatch.setattr(startup, "SHORT_S", 0.5)
    r = startup.run_startup_bench(duration_s=1.0, repeats=1)
    for key in ("python", "import_numba", "help", "params_json", "estimate_short",
                "estimate_long"):
        assert r[f"{key}_wall_s"] > 0 and r[f"{key}_cpu_s"] > 0
    assert r["estimate_long_real_time_factor"] == pytest.approx(1.0 / r["estimate_long_wall_s"])
    assert set(r["goals_met"]) == {"help_under_0.25_s", "params_json_under_0.25_s",
                                   "estimate_0.5s_at_25x", "estimate_1s_at_100x"}


def test_offline_median_is_numpys() -> None:
    """The median on ``estimate``'s path (input rate, order grid) without numpy.ma's
    import: numpy's bits."""
    import numpy as np

    from powertrain_sim.signals.median import median as _median

    rng = np.random.default_rng(7)
    for n in (1, 2, 3, 4, 999, 1000):
        for _ in range(20):
            x = 1e9 / rng.integers(900_000, 1_100_000, n)
            assert _median(x) == float(np.median(x))
