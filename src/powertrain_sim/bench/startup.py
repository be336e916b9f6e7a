"""Benchmark of start-up: whole commands as a user runs them, each a new process.

Every case is run once untimed (the warm run: Python's bytecode and numba's kernel cache
in place), then ``repeats`` times; the figures are the medians of wall-clock and of the
child's CPU time (user + system, less sensitive to the machine's load than wall-clock).
``estimate`` runs on synthetic 1 kHz start-up bags made first, outside the timing; its
whole-process real-time factor is the input's duration over the command's wall-clock.
With ``cold``, also ``warmup`` in an empty numba cache (the first run on a fresh
machine), then the first ``estimate`` in that cache.
"""

from __future__ import annotations

import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ..offline import synth_bag
from ..signals import startup_trace
from . import machine

DURATION_S = 300.0  # the long bag; the short one is SHORT_S
SHORT_S = 10.0
REPEATS = 5
#: issue 17's goals: --help and params --json under 0.25 s warm; estimate whole process
#: >= 25x real time on a 10 s bag, >= 100x on a 300 s bag
HELP_GOAL_S, SHORT_GOAL_RTF, LONG_GOAL_RTF = 0.25, 25.0, 100.0


def _run(args: Sequence[str], env: dict[str, str] | None = None) -> tuple[float, float, str]:
    """Wall-clock and CPU seconds of one child process, and its standard output."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.run(list(args), capture_output=True, text=True, env=env, timeout=900)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(args)}: exit {proc.returncode}: {proc.stderr.strip()[-500:]}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu, proc.stdout


def _median(args: Sequence[str], repeats: int, fresh: Path | None = None) -> dict[str, float]:
    """One untimed run, then the medians of ``repeats``; ``fresh``: an output folder each
    run must not find (removed after every run)."""
    walls, cpus = [], []
    for i in range(repeats + 1):
        wall, cpu, _ = _run(args)
        if fresh is not None:
            _remove(fresh)
        if i:
            walls.append(wall)
            cpus.append(cpu)
    return {"wall_s": statistics.median(walls), "cpu_s": statistics.median(cpus)}


def _remove(path: Path) -> None:
    import shutil

    shutil.rmtree(path, ignore_errors=True)


def run_startup_bench(duration_s: float = DURATION_S, repeats: int = REPEATS,
                      cold: bool = False) -> dict[str, Any]:
    cli = [sys.executable, "-m", "powertrain_sim"]
    load = os.getloadavg()[0]
    out: dict[str, Any] = {}
    floors = {"python": [sys.executable, "-c", "pass"],
              "import_numpy": [sys.executable, "-c", "import numpy"],
              "import_numba": [sys.executable, "-c", "import numba"]}
    cases = {"help": [*cli, "--help"], "params_json": [*cli, "params", "--json"]}
    for name, args in {**floors, **cases}.items():
        for k, v in _median(args, repeats).items():
            out[f"{name}_{k}"] = v
    with tempfile.TemporaryDirectory(prefix="ptsim-bench-") as tmp:
        for key, seconds in (("estimate_short", SHORT_S), ("estimate_long", duration_s)):
            bag, dest = Path(tmp) / key, Path(tmp) / f"{key}_out"
            synth_bag(startup_trace(duration_s=seconds), bag)
            m = _median([*cli, "estimate", str(bag), "--out", str(dest), "--json"], repeats, dest)
            out |= {f"{key}_input_s": seconds, f"{key}_wall_s": m["wall_s"],
                    f"{key}_cpu_s": m["cpu_s"], f"{key}_real_time_factor": seconds / m["wall_s"]}
        if cold:
            out |= _cold(cli, Path(tmp))
    out["goals_met"] = {
        "help_under_0.25_s": out["help_wall_s"] < HELP_GOAL_S,
        "params_json_under_0.25_s": out["params_json_wall_s"] < HELP_GOAL_S,
        f"estimate_{SHORT_S:g}s_at_25x": out["estimate_short_real_time_factor"] >= SHORT_GOAL_RTF,
        f"estimate_{duration_s:g}s_at_100x": out["estimate_long_real_time_factor"] >= LONG_GOAL_RTF,
    }
    return {**out, "repeats": repeats, "load_average_1min": [load, os.getloadavg()[0]],
            "machine": machine()}


def _cold(cli: list[str], tmp: Path) -> dict[str, Any]:
    """``warmup`` in an empty cache, then the first estimate of the short bag there."""
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp / "numba_cache")}
    wall, cpu, text = _run([*cli, "warmup", "--json"], env)
    warm = json.loads(text)
    dest = tmp / "cold_out"
    wall2, cpu2, _ = _run([*cli, "estimate", str(tmp / "estimate_short"), "--out", str(dest),
                           "--json"], env)
    return {"cold_warmup_wall_s": wall, "cold_warmup_cpu_s": cpu,
            "cold_warmup_compiled": warm["compiled"],
            "first_estimate_after_warmup_wall_s": wall2,
            "first_estimate_after_warmup_cpu_s": cpu2}
