"""The work of one bag, as it runs on a Dask worker: a plain function of a picklable job.

``process_bag(job)``: hash the bag; reuse DIR/bags/NAME/result.json where it was made from
the same bag content, configuration and software (unless ``force``); else analyse the bag
as ``analyze`` does (a bare flywheel bag through the model first, kept with ``keep_bags``),
write its report (report.html, metrics.json) and result.json, and return its rows. A bad
bag never raises here: its row says why (status "failed", error one line).
"""

from __future__ import annotations

import dataclasses
import importlib.util
import json
import os
import socket
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .. import interrupt
from ..fsutil import atomic_write_text, remove_path, replacing
from ..params import DrivelineParams
from . import keys
from .events import bag_events

RESULT = "result.json"
REPORT = "report.html"
KEPT_BAG = "estimated"
#: the per-bag reports load plotly.js from one copy at the top of DIR
PLOTLY_JS = "plotly.min.js"
MODES = ("open-loop", "observer")


def observer_available() -> bool:
    """Whether this powertrain_sim has the state observer (``powertrain_sim.observe``)."""
    return importlib.util.find_spec("powertrain_sim.observe") is not None


def warm_up(params: DrivelineParams) -> float:
    """Import the analysis and load the compiled kernels in this worker (seconds taken), so
    that the first bag's work is a bag's work; a run calls it on every worker first."""
    t0 = time.perf_counter()
    import numpy as np

    from ..integrate import Stepper
    from ..report import interactive, write  # noqa: F401 (plotly, matplotlib-free)

    Stepper(params, average=False).step(np.arange(3) * 1e-3, np.ones(3))
    return time.perf_counter() - t0


@dataclass(frozen=True)
class BagJob:
    path: str  # the bag (a path every worker sees)
    name: str  # DIR/bags/<name>
    out: str  # DIR
    params: DrivelineParams
    config_hash: str
    mode: str = "open-loop"
    keep_bags: bool = False
    force: bool = False
    vehicle: str | None = None  # from --vehicle-from
    date: str | None = None


@dataclass
class BagResult:
    rows: list[dict[str, Any]]  # the bag's row first, then one per event
    skipped: bool  # reused from an earlier run
    work_s: float  # wall-clock of this call on the worker
    worker_pid: int
    cpu_s: float = 0.0  # CPU time of this call on the worker (its process)


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split()) or "no details"
    return f"{type(exc).__name__}: {text}"


def process_bag(job: BagJob) -> BagResult:
    t0, c0 = time.perf_counter(), time.process_time()
    folder = Path(job.out) / "bags" / job.name
    base: dict[str, Any] = {"bag": job.name, "bag_path": job.path, "vehicle": job.vehicle,
                            "date": job.date, "mode": job.mode,
                            "software_version": keys.software_version(),
                            "param_hash": keys.param_hash(job.params),
                            "config_hash": job.config_hash, "bag_hash": None,
                            "worker": f"{socket.gethostname()}:{os.getpid()}"}
    try:
        base["bag_hash"] = keys.content_hash(Path(job.path))
    except OSError as exc:
        return _finish(folder, [_failed(base, exc)], t0, c0)
    if not job.force and (old := _reusable(folder, base, job.keep_bags)) is not None:
        return BagResult(old, True, time.perf_counter() - t0, os.getpid())
    with replacing(folder):  # a run stopped half-way leaves the old result in place
        folder.mkdir(parents=True, exist_ok=True)
        try:
            if job.mode == "observer" and not observer_available():
                raise RuntimeError("observer mode not available")
            rows = _analyse(job, folder, base)
        except interrupt.Interrupted:
            raise
        except Exception as exc:  # a bad bag, of whatever kind: its row says why
            rows = [_failed(base, exc)]
        return _finish(folder, rows, t0, c0)


def _finish(folder: Path, rows: list[dict[str, Any]], t0: float, c0: float) -> BagResult:
    folder.mkdir(parents=True, exist_ok=True)
    rows[0]["work_s"] = time.perf_counter() - t0
    atomic_write_text(folder / RESULT, json.dumps({"rows": rows}, indent=1, allow_nan=False)
                      + "\n")  # last: its presence means the bag is done
    return BagResult(rows, False, time.perf_counter() - t0, os.getpid(),
                     time.process_time() - c0)


def _reusable(folder: Path, base: dict[str, Any], keep_bags: bool) -> list[dict[str, Any]] | None:
    try:
        rows = json.loads((folder / RESULT).read_text())["rows"]
        first = rows[0]
    except (OSError, ValueError, KeyError, IndexError, TypeError):
        return None
    same = all(first.get(k) == base[k] for k in ("bag_hash", "config_hash", "software_version"))
    if not same or (keep_bags and first.get("status") == "ok" and first.get("ran_model")
                    and not (folder / KEPT_BAG).is_dir()):
        return None
    for r in rows:  # the path and the vehicle pattern may differ from the earlier run's
        r.update(bag=base["bag"], bag_path=base["bag_path"])
        if base["vehicle"] is not None:
            r.update(vehicle=base["vehicle"], date=base["date"] or r.get("date"))
    return rows


def _failed(base: dict[str, Any], exc: BaseException) -> dict[str, Any]:
    return {**base, "row": "bag", "status": "failed", "error": _one_line(exc)}


def _analyse(job: BagJob, folder: Path, base: dict[str, Any]) -> list[dict[str, Any]]:
    from ..bag import bag_summary
    from ..io import open_input
    from ..report.analyze import analyze
    from ..report.write import Views, analysis_json, write_analysis
    from .inputs import vehicle_from_metadata
    from .table import bag_row, event_rows

    keep = folder / KEPT_BAG if job.keep_bags else None
    if keep is not None:
        remove_path(keep)
    with open_input(job.path) as bag:
        a = dataclasses.replace(analyze(bag, job.params, keep=keep), bag=job.path)
        info = bag_summary(bag)
    v = Views(a)
    j = analysis_json(a, v)
    write_analysis(a, folder, pngs=False, plotlyjs=f"../../{PLOTLY_JS}")
    meta = {**info["custom_data"], **{k.removeprefix("input bag: "): val
                                      for k, val in a.custom_data.items()}}
    row = {**base, "vehicle": job.vehicle or vehicle_from_metadata(meta)}
    row = bag_row(row, j, info, report=f"bags/{job.name}/{REPORT}",
                  kept=f"bags/{job.name}/{KEPT_BAG}" if a.estimated and keep else None)
    return [row, *event_rows(row, bag_events(a))]
