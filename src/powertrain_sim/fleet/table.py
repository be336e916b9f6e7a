"""The fleet table: a row per bag and per event, written as fleet.parquet and fleet.csv.

Columns (docs/fleet.md): who and when, the analysis window's metrics (the paper's Table 2
quantities among them), the input counts, provenance, status. Written by rename, so that
a reader (or a Ctrl-C) never finds half a table.
"""

from __future__ import annotations

import datetime as dt
import os
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ..io.channels import ChannelError

METRICS = ("theta01_dot_max_rpm", "theta01_dot_min_rpm", "theta01_dot_pp_rpm", "t_max_s",
           "rattle_23_pct", "rattle_34_pct", "loss_fraction_23", "loss_fraction_34", "n_samples")
#: the estimator's input counts (gate.InputCounts, with "rejected") and the reader's skips
COUNTS = ("accepted", "rejected", "nonfinite", "negative", "absurd", "backwards", "repeated",
          "future", "gaps", "time_resets", "resets", "wrong_joint", "empty_velocity",
          "undecodable")

#: name, arrow type name, unit or meaning
COLUMNS: tuple[tuple[str, str, str], ...] = (
    ("row", "string", "bag | start-up | shut-down | rattle episode"),
    ("bag", "string", "name: its report is bags/<bag>/report.html"),
    ("bag_path", "string", "the input as the run found it"),
    ("vehicle", "string", "from --vehicle-from, else the bag's metadata (vehicle_id)"),
    ("date", "string", "YYYY-MM-DD: from --vehicle-from, else the bag's start (UTC)"),
    ("start_utc", "timestamp", "the bag's first message (UTC)"),
    ("status", "string", "ok | failed"),
    ("error", "string", "why it failed (one line)"),
    ("event", "int64", "index of the event within the bag (event rows)"),
    ("t_start_s", "float64", "window (bag row) or event start, s of model time"),
    ("t_end_s", "float64", "window end or event end, s"),
    ("window_source", "string", "bag row: start-up event | whole recording"),
    *((m, "int64" if m == "n_samples" else "float64", "Eqs. (8)-(9), Table 2") for m in METRICS),
    ("dtheta01_envelope_max_rpm", "float64", "peak-hold envelope, bag row"),
    ("stage_transitions", "int64", "stage I/II crossings in the window, bag row"),
    ("duration_s", "float64", "the bag's duration"),
    ("ran_model", "bool", "a bare flywheel bag, run through the model"),
    *((f"input_{c}", "int64", "input samples counted") for c in COUNTS),
    ("mode", "string", "open-loop | observer"),
    ("software_version", "string", "version+src.<source digest>"),
    ("param_hash", "string", "sha256 of the parameter set (16 hex)"),
    ("config_hash", "string", "parameters and run settings (16 hex)"),
    ("bag_hash", "string", "sha256 of the bag's files (32 hex)"),
    ("report", "string", "the bag's report, relative to the fleet folder"),
    ("kept_bag", "string", "the estimated bag (--keep-bags), relative"),
    ("work_s", "float64", "wall-clock of the bag's work on its worker"),
    ("worker", "string", "host:pid of the process that analysed the bag"),
)
NAMES = tuple(c for c, _, _ in COLUMNS)


def bag_row(base: dict[str, Any], j: dict[str, Any], info: dict[str, Any], report: str,
            kept: str | None) -> dict[str, Any]:
    """The bag's row from ``analysis_json`` (what ``analyze --json`` prints) and ``bag_summary``."""
    start = info["start_ns"] if info["messages"] else None
    counts = j.get("input_counts") or {}
    row = {**base, "row": "bag", "status": "ok", "error": None,
           "start_ns": start, "t_start_s": j["window_s"][0], "t_end_s": j["window_s"][1],
           "window_source": j["window_source"], **{m: j["metrics"][m] for m in METRICS},
           "dtheta01_envelope_max_rpm": j["dtheta01_envelope_max_rpm"],
           "stage_transitions": j["stage_transitions"]["total"],
           "duration_s": info["duration_s"], "ran_model": j["ran_model"],
           **{f"input_{c}": counts.get(c) for c in COUNTS},
           "report": report, "kept_bag": kept}
    if row.get("date") is None and start is not None:
        row["date"] = dt.datetime.fromtimestamp(start // 1_000_000_000, tz=dt.UTC).date().isoformat()
    return row


def event_rows(bag: dict[str, Any], events: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    keep = ("bag", "bag_path", "vehicle", "date", "start_ns", "status", "mode",
            "software_version", "param_hash", "config_hash", "bag_hash", "report")
    return [{**{k: bag.get(k) for k in keep}, "row": e["kind"], "event": i,
             **{k: v for k, v in e.items() if k != "kind"}} for i, e in enumerate(events)]


def _pa() -> Any:
    try:
        import pyarrow as pa
    except ImportError:
        raise ChannelError("the fleet table needs pyarrow: pip install 'powertrain_sim[fleet]'") \
            from None
    return pa


def to_arrow(rows: Sequence[dict[str, Any]], metadata: dict[str, str]) -> Any:
    """The rows as a pyarrow Table with the columns of ``COLUMNS`` (absent values null),
    bags in the order given, each followed by its events."""
    pa = _pa()
    types = {"string": pa.string(), "float64": pa.float64(), "int64": pa.int64(),
             "bool": pa.bool_(), "timestamp": pa.timestamp("ns", tz="UTC")}
    fields = [pa.field(n, types[t], metadata={"meaning": m}) for n, t, m in COLUMNS]
    data: dict[str, list[Any]] = {n: [] for n in NAMES}
    for r in rows:
        for n in NAMES:
            data[n].append(r.get("start_ns") if n == "start_utc" else r.get(n))
    arrays = [pa.array(data[f.name], f.type) for f in fields]
    return pa.Table.from_arrays(arrays, schema=pa.schema(fields, metadata=metadata))


def write_table(rows: Sequence[dict[str, Any]], out: Path, metadata: dict[str, str]) -> list[Path]:
    """fleet.parquet and fleet.csv in ``out``, each replaced by a rename."""
    import pyarrow.csv as pacsv
    import pyarrow.parquet as pq

    tab = to_arrow(rows, metadata)
    paths = [out / "fleet.parquet", out / "fleet.csv"]
    for path, write in zip(paths, (pq.write_table, pacsv.write_csv), strict=True):
        fd, tmp = tempfile.mkstemp(dir=out, prefix=f".{path.name}.", suffix=".tmp")
        os.close(fd)
        try:
            write(tab, tmp)
            os.chmod(tmp, 0o644)
            os.replace(tmp, path)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
    return paths
