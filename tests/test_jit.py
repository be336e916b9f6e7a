"""The deferred ``njit`` and the ahead-of-time kernels (``_jit``, issue 17): the check that
keeps an export from a call it was not built for, and, in fresh interpreters, ``estimate``
without numba giving the JIT's messages bit for bit, and the fall-back to numba.

The module is built by ``powertrain-sim warmup`` (the set-up command); where it is missing
(a checkout edited since), conftest's ``ahead_of_time`` builds it the same way.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from powertrain_sim import _jit
from powertrain_sim.resources import bundled_bag

F8, I8 = ("f",), ("i",)


def _arr(dtype: str, ndim: int, readonly_ok: bool = False) -> tuple:
    return ("a", np.dtype(dtype).char, ndim, readonly_ok)


def test_fits_takes_exactly_the_types_an_export_was_built_for() -> None:
    spec = (_arr("f8", 1), F8, I8, ("t", (_arr("i8", 1), _arr("f8", 2, True))))
    a, m = np.zeros(3), np.zeros((2, 2))
    good = (a, 1.0, 2, (np.zeros(2, dtype=np.int64), m))
    assert _jit._fits(good, spec)
    assert _jit._fits((a, np.float64(1.0), np.int64(2), good[3]), spec)
    ro = m.copy()
    ro.flags.writeable = False
    assert _jit._fits((a, 1.0, 2, (good[3][0], ro)), spec)  # read-only where the export reads
    wrong = [
        (a.astype(np.int64), 1.0, 2, good[3]),  # pycc would read int64 as float64
        (a.astype(np.float32), 1.0, 2, good[3]),  # ... and crash on float32
        (np.zeros((3, 2))[:, 0], 1.0, 2, good[3]),  # not C-contiguous
        (a[None], 1.0, 2, good[3]),  # another ndim
        (a, 1, 2, good[3]),  # an int where numba would compile an int64 version
        (a, 1.0, 2.0, good[3]),
        (a, 1.0, True, good[3]),  # numba types a bool as boolean
        (a, 1.0, 2, [good[3][0], m]),  # a list is not a tuple
        (a, 1.0, 2),  # too few
        (a, 1.0, 2, (good[3][0],)),
    ]
    for args in wrong:
        assert not _jit._fits(args, spec), args
    ro_a = a.copy()
    ro_a.flags.writeable = False
    assert not _jit._fits((ro_a, 1.0, 2, good[3]), spec)  # the export may write into it


def test_spec_of_numba_types() -> None:
    from numba.core import types as T

    arr = T.Array(T.float64, 2, "C")
    assert _jit._spec(arr) == ["a", "d", 2, False]
    assert _jit._spec(T.Array(T.uint8, 1, "C", readonly=True)) == ["a", "B", 1, True]
    assert _jit._spec(T.Tuple((T.int64, arr))) == ["t", [["i"], ["a", "d", 2, False]]]
    for ty in (T.Array(T.float64, 1, "A"), T.float32, T.boolean):
        with pytest.raises(ValueError, match="no ahead-of-time check"):
            _jit._spec(ty)


ESTIMATE = """
import json, sys
from powertrain_sim.cli import main
status = main({argv!r})
print(json.dumps({{"status": status, "numba": sorted(m for m in sys.modules
                  if m.split('.')[0] in ('numba', 'llvmlite', 'scipy', 'rosbags'))}}), file=sys.stderr)
"""


def _estimate(out: Path, env: dict[str, str]) -> dict:
    argv = ["estimate", str(bundled_bag("startup_demo")), "--out", str(out), "--json"]
    proc = subprocess.run([sys.executable, "-c", ESTIMATE.format(argv=argv)],
                          capture_output=True, text=True, timeout=900, env=env)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return json.loads(proc.stderr.strip().splitlines()[-1])


def _messages(folder: Path) -> list[tuple[str, int, bytes]]:
    from mcap.reader import make_reader

    (path,) = folder.glob("*.mcap")
    with path.open("rb") as f:
        return [(c.topic, m.log_time, m.data) for _s, c, m in make_reader(f).iter_messages()]


def test_estimate_runs_without_numba_and_gives_the_jits_messages(ahead_of_time: Path,
                                                                 tmp_path: Path) -> None:
    manifest = json.loads((ahead_of_time / _jit.MANIFEST).read_text())
    assert set(manifest) == set(_jit.AHEAD)  # the warm-up compiled every one of them
    env = {k: v for k, v in os.environ.items() if k != "POWERTRAIN_SIM_NO_AOT"}
    aot = _estimate(tmp_path / "aot", env)
    jit = _estimate(tmp_path / "jit", {**env, "POWERTRAIN_SIM_NO_AOT": "1"})
    assert aot == {"status": 0, "numba": []}
    assert jit["status"] == 0 and "numba" in jit["numba"]
    a, j = _messages(tmp_path / "aot"), _messages(tmp_path / "jit")
    assert len(a) > 20_000 and a == j


FALLBACK = """
import json, sys
import numpy as np
from powertrain_sim import _jit
from powertrain_sim.signals import metrics
assert _jit.ahead() and not _jit.realized()
args = (0.25, 1.0, 2.0, 3.0)
fit = metrics._t_abs_max(*args)  # the export's types
before = "numba" in sys.modules
odd = metrics._t_abs_max(0, 1.0, 2.0, 3.0)  # an int where the export takes a float
print(json.dumps([before, "numba" in sys.modules, _jit.realized(), fit,
                  metrics._t_abs_max.py_func(*args), odd,
                  metrics._t_abs_max.py_func(0, 1.0, 2.0, 3.0)]))
"""


def test_a_call_the_export_was_not_built_for_goes_to_numba(ahead_of_time: Path) -> None:
    env = {k: v for k, v in os.environ.items() if k != "POWERTRAIN_SIM_NO_AOT"}
    proc = subprocess.run([sys.executable, "-c", FALLBACK], capture_output=True, text=True,
                          timeout=900, env=env)
    assert proc.returncode == 0, proc.stderr[-2000:]
    before, after, realized, fit, py_fit, odd, py_odd = json.loads(proc.stdout)
    assert (before, after, realized) == (False, True, True)
    assert fit == py_fit and odd == py_odd


def test_a_module_of_another_source_is_not_loaded(tmp_path: Path) -> None:
    """The module's folder is named by the source's hash: another cache folder (or an
    edited source) has none, and every kernel is numba's."""
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "cache")}
    code = ("from powertrain_sim import _jit; print(_jit.folder().parent, bool(_jit.ahead()))")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=300, env=env)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert proc.stdout.split() == [str(tmp_path / "cache"), "False"]
