"""A bag's contents as tables, and the tables as Parquet, CSV or MDF4 files.

Tables, one per topic, SI units (``table.Column``), every one with its stamps (int64 ns):

- ``/flywheel/joint_states``: ``omega0_input`` (rad/s), the input as recorded;
- ``/clutch_hub/joint_states``: ``omega1_measured`` (rad/s), where the bag has one;
- ``/driveline/joint_states``: ``theta0..theta4`` (rad), ``omega0..omega4`` (rad/s);
- ``/driveline/clutch``: ``theta01`` (rad), ``dtheta01`` (rad/s), ``T01`` (N m);
- ``/driveline/gear_mesh``: ``delta23``, ``delta34`` (m), ``ddelta23``, ``ddelta34`` (m/s),
  ``F23``, ``F34`` (N);
- ``/driveline/metrics/theta01_dot_pp`` (rad/s), ``rattle_23``, ``rattle_34`` (%);
- ``/driveline/events``: one row per start-up (its window and Table 2 metrics, SI), as the
  node recorded them, else as ``signals.events`` detects them on the recorded states.

``wide``: one table at the output rate (the driveline stamps): the states, the running
metrics as last published at or before each stamp, the measured hub speed interpolated
(NaN outside its span). A bare input bag's wide table is its input.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .. import __version__
from ..bag import BagError, bag_summary, open_bag, read_flywheel
from ..models import frame as F
from ..outputs import JOINT_TOPICS, read_driveline
from ..params import DrivelineParams, load_params, params_from_mapping
from ..signals.inputs import RPM
from .channels import ChannelError
from .importer import FLYWHEEL_TOPIC, HUB_JOINT, HUB_TOPIC
from .table import Column, Table, split_label

FORMATS = {".parquet": "parquet", ".csv": "csv", ".mf4": "mdf4"}
EVENTS = "/driveline/events"
#: the keys of ``StartupEvent.to_json`` (the node's event values): the columns of an events
#: table with no rows
EVENT_KEYS = ("t_start_s", "t_end_s", "theta01_dot_max_rpm", "theta01_dot_min_rpm",
              "theta01_dot_pp_rpm", "t_max_s", "rattle_23_pct", "rattle_34_pct",
              "loss_fraction_23", "loss_fraction_34", "n_samples")


def _stamps(t0_ns: int, t: np.ndarray) -> np.ndarray:
    return t0_ns + np.rint(np.asarray(t) * 1e9).astype(np.int64)


def _driveline(fr: np.ndarray, stamps: np.ndarray, p: DrivelineParams) -> list[Table]:
    th1 = fr[:, F.THETA0] - fr[:, F.THETA01]
    th2 = th1 - fr[:, F.THETA12]
    th3 = (fr[:, F.DELTA23] - p.r_hi * th2) / p.r_ho
    th4 = (fr[:, F.DELTA34] - p.r_ui * th3) / p.r_uo
    omegas = [fr[:, c] for c in (F.OMEGA0, F.OMEGA1, F.OMEGA2, F.OMEGA3, F.OMEGA4)]
    js = [Column(f"theta{i}", "rad", v) for i, v in enumerate((fr[:, F.THETA0], th1, th2, th3, th4))]
    js += [Column(f"omega{i}", "rad/s", v) for i, v in enumerate(omegas)]
    clutch = [Column("theta01", "rad", fr[:, F.THETA01]),
              Column("dtheta01", "rad/s", fr[:, F.OMEGA0] - fr[:, F.OMEGA1]),
              Column("T01", "N m", fr[:, F.T01])]
    mesh = [Column("delta23", "m", fr[:, F.DELTA23]), Column("delta34", "m", fr[:, F.DELTA34]),
            Column("ddelta23", "m/s", p.r_hi * fr[:, F.OMEGA2] + p.r_ho * fr[:, F.OMEGA3]),
            Column("ddelta34", "m/s", p.r_ui * fr[:, F.OMEGA3] + p.r_uo * fr[:, F.OMEGA4]),
            Column("F23", "N", fr[:, F.F23]), Column("F34", "N", fr[:, F.F34])]
    return [Table("/driveline/joint_states", stamps, js), Table("/driveline/clutch", stamps, clutch),
            Table("/driveline/gear_mesh", stamps, mesh)]


def _event_columns(rows: list[dict[str, float]]) -> list[Column]:
    """Event rows as columns in SI: ``..._rpm`` keys become ``..._rad_s``."""
    keys = list(dict.fromkeys(k for r in rows for k in r)) if rows else list(EVENT_KEYS)
    cols = []
    for k in keys:
        v = np.array([r.get(k, np.nan) for r in rows], dtype=np.float64)
        if k.endswith("_rpm"):
            k, v = k[:-4] + "_rad_s", v * RPM
        name, unit = split_label(k)
        cols.append(Column(name, unit, v))  # loss fractions and counts: no unit
    return cols


def _recorded_events(bag: Path) -> tuple[np.ndarray, list[dict[str, float]]] | None:
    with open_bag(bag) as reader:
        conns = [c for c in reader.connections if c.topic.endswith("driveline/events")]
        if not conns:
            return None
        stamps, rows = [], []
        for conn, log_ns, data in reader.messages(connections=conns):
            try:
                msg = reader.deserialize(data, conn.msgtype)
                row = {kv.key: float(kv.value) for kv in msg.values}
            except Exception:  # an event that is not ours: left out
                continue
            stamps.append(log_ns)
            rows.append(row)
    return np.array(stamps, dtype=np.int64), rows


def bag_tables(bag: str | Path, config: str | Path | None = None) -> tuple[list[Table], dict[str, str], int]:
    """Every table of the bag (see the module doc), its metadata and its time origin (ns)."""
    from ..signals.events import StartupDetector

    bag = Path(bag)
    with open_bag(bag) as reader:  # each opening parses metadata.yaml again: once here
        names = {c.topic for c in reader.connections}
    driveline = all(any(n.lstrip("/") == t or n.endswith("/" + t) for n in names)
                    for t in JOINT_TOPICS)
    tables: list[Table] = []
    try:
        src = read_flywheel(bag)
        tables.append(Table(FLYWHEEL_TOPIC, src.stamps_ns, [Column("omega0_input", "rad/s", src.omega0)]))
    except BagError:
        src = None  # a bag of outputs only
    if HUB_TOPIC in names:
        hub = read_flywheel(bag, HUB_TOPIC, HUB_JOINT)
        tables.append(Table(HUB_TOPIC, hub.stamps_ns, [Column("omega1_measured", "rad/s", hub.omega0)]))
    if not driveline:
        if src is None:
            raise BagError(f"{bag}: neither a flywheel input nor driveline outputs to export")
        t0 = int(src.stamps_ns.min())
        return tables, _meta(bag_summary(bag)["custom_data"], bag, t0), t0
    rec = read_driveline(bag)
    meta = _meta(rec.custom_data, bag, rec.t0_ns)
    p = (params_from_mapping(rec.params, f"{bag}: recorded parameters") if rec.params
         else load_params(config))
    stamps = _stamps(rec.t0_ns, rec.frames[:, F.T])
    tables += _driveline(rec.frames, stamps, p)
    units = {"theta01_dot_pp": "rad/s", "rattle_23": "%", "rattle_34": "%"}
    for name, (t, v) in rec.running.items():
        tables.append(Table(f"/driveline/metrics/{name}", _stamps(rec.t0_ns, t),
                            [Column(name, units.get(name, ""), v)]))
    recorded = _recorded_events(bag) if any(n.endswith("driveline/events") for n in names) else None
    if recorded is not None:
        ev_ns, rows = recorded
        meta["powertrain_sim.export.events"] = "as recorded"
    else:
        found = StartupDetector(p.b).update(rec.frames)
        rows = [e.to_json() for e in found]
        ev_ns = np.array([_stamps(rec.t0_ns, np.array([e.t_end]))[0] for e in found], dtype=np.int64)
        meta["powertrain_sim.export.events"] = "detected on the recorded states (signals.events)"
    tables.append(Table(EVENTS, ev_ns, _event_columns(rows)))
    return tables, meta, rec.t0_ns


def _meta(custom: dict[str, Any], bag: Path, t0_ns: int) -> dict[str, str]:
    return {**{str(k): str(v) for k, v in custom.items()},
            "powertrain_sim.export.version": __version__,
            "powertrain_sim.export.source_bag": bag.name, "powertrain_sim.export.t0_ns": str(t0_ns)}


def select(tables: list[Table], topics: Sequence[str] | None) -> list[Table]:
    """The tables of ``topics`` (full or relative names); one unknown: an error listing them."""
    if not topics:
        return tables
    by = {t.topic: t for t in tables}
    out = []
    for want in topics:
        hits = [t for t in tables if t.topic == want or t.topic.lstrip("/") == want.lstrip("/")]
        if not hits:
            raise ChannelError(f"--topics {want}: not in the bag; topics: {', '.join(by)}")
        out += [h for h in hits if h not in out]
    return out


def wide(tables: list[Table]) -> Table:
    """One table on the driveline stamps (else the input's): see the module doc."""
    by = {t.topic: t for t in tables}
    base = by.get("/driveline/joint_states") or by.get(FLYWHEEL_TOPIC) or \
        next((t for t in tables if t.topic != EVENTS), None)
    if base is None:
        raise ChannelError("--wide: no table with a time base among the topics chosen")
    ns = base.stamps_ns
    cols: list[Column] = []
    seen: set[str] = set()
    for tab in tables:
        if tab.topic == EVENTS:
            continue  # a row per event, no time base: its own table only
        for c in tab.columns:
            if c.label in seen:
                continue
            seen.add(c.label)
            if tab is base or np.array_equal(tab.stamps_ns, ns):
                cols.append(c)
            elif tab.topic == HUB_TOPIC or tab.topic == FLYWHEEL_TOPIC:  # measured: interpolated
                v = np.interp(ns, tab.stamps_ns, c.values, left=np.nan, right=np.nan)
                cols.append(Column(c.name, c.unit, v, "interpolated onto the output stamps"))
            else:  # published values: the last at or before each stamp
                j = np.searchsorted(tab.stamps_ns, ns, side="right") - 1
                v = np.where(j >= 0, c.values[np.clip(j, 0, None)], np.nan)
                cols.append(Column(c.name, c.unit, v, "last value at or before the stamp"))
    return Table("wide", ns, cols)


def export_bag(bag: str | Path, out: str | Path, topics: Sequence[str] | None = None,
               as_wide: bool = False, config: str | Path | None = None) -> dict[str, Any]:
    """Write the bag's tables to ``out`` (format from its suffix); a summary of what was written.

    Parquet and CSV: a folder ``out`` with one file per topic (``driveline_clutch.parquet``),
    or with ``as_wide`` the one file ``out``. MDF4: one file, a channel group per table."""
    out = Path(out)
    fmt = FORMATS.get(out.suffix.lower())
    if fmt is None:
        raise ChannelError(f"--out {out}: the suffix names the format: .parquet, .csv or .mf4")
    tables, meta, t0 = bag_tables(bag, config)
    tables = select(tables, topics)
    if as_wide:
        tables = [wide(tables)]
    start = min((int(t.stamps_ns.min()) for t in tables if t.stamps_ns.size), default=t0)
    files: list[Path] = []
    if fmt == "mdf4":
        from .mdf import write_mdf

        write_mdf(tables, out, meta, start)
        files.append(out)
    else:
        if not as_wide:
            out.mkdir(parents=True, exist_ok=True)
        for tab in tables:
            path = out if as_wide else out / f"{tab.slug}{out.suffix.lower()}"
            if fmt == "parquet":
                from .parquet import write_parquet

                write_parquet(tab, path, meta, t0)
            else:
                from .csv import write_csv

                write_csv(tab, path, meta, t0)
            files.append(path)
    return {"bag": str(bag), "out": str(out), "format": fmt, "wide": as_wide,
            "tables": {t.topic: {"rows": int(t.stamps_ns.size), "columns": [c.label for c in t.columns]}
                       for t in tables},
            "files": [str(f) for f in files], "events": meta.get("powertrain_sim.export.events"),
            "metadata_keys": sorted(meta)}
