"""A measurement file (MDF4, CSV) into a rosbag2 bag of the project's input layout.

/flywheel/joint_states: sensor_msgs/JointState, joint ``flywheel``, velocity in rad/s,
header stamp = the file's start time + the channel's time (int64 ns), log time the same.
/clutch_hub/joint_states: joint ``clutch_hub_joint``, the measured hub speed, where the
file has one.

The flywheel channel is kept as it is, uniform or not (the estimator steps on the stamps
and its input gate bridges or re-initialises over gaps); its NaN samples are left out of
the bag and counted (``nan_samples``, ``nan_gaps``, ``longest_gap_s``). A hub channel on
another time base (another rate, or its own gaps) is resampled onto the flywheel's stamps
by linear interpolation between its good samples; instants outside its span, or between
two good hub samples further apart than twice its median interval, get no hub message
(counted, ``hub_uncovered``).
"""

from __future__ import annotations

import json
import shutil
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .. import __version__
from ..bag import HUB_JOINT, HUB_TOPIC, SENSOR_DATA, BagError, BagWriter, Topic
from ..bag.cdr import JointStateLayout
from .channels import (
    FLYWHEEL_PATTERNS,
    HUB_PATTERNS,
    SCALE,
    Channel,
    ChannelError,
    Measurement,
    find_channel,
    gaps,
    unit_of,
)

FLYWHEEL_TOPIC, FLYWHEEL_JOINT = "/flywheel/joint_states", "flywheel"
JOINT_STATE = "sensor_msgs/msg/JointState"
SUFFIXES = {".mf4": "mdf4", ".mdf": "mdf4", ".csv": "csv", ".txt": "csv", ".tsv": "csv"}


@dataclass(frozen=True)
class ImportOptions:
    """The channel choice of ``import`` (and of a measurement given to another command)."""

    flywheel: str | None = None  # channel name; None: the default search
    hub: str | None = None  # None: the default search, no hub if nothing matches
    units: str | None = None  # "rpm" | "rad_s"; None: from the channel's unit or name
    time_channel: str | None = None  # CSV: the time column; MDF: a channel of times (s)


def is_measurement(path: str | Path) -> bool:
    """Whether ``path`` is a measurement file (by its suffix), not a bag."""
    p = Path(path)
    return p.suffix.lower() in SUFFIXES and not p.is_dir()


def read_measurement(path: str | Path, time_channel: str | None = None) -> Measurement:
    p = Path(path)
    if not p.is_file():
        raise ChannelError(f"{p}: no such file")
    fmt = SUFFIXES.get(p.suffix.lower())
    if fmt == "mdf4":
        from .mdf import read_mdf

        return read_mdf(p)
    if fmt == "csv":
        from .csv import read_csv

        return read_csv(p, time_channel)
    raise ChannelError(f"{p}: not a measurement file (.mf4, .mdf, .csv, .txt, .tsv)")


def _retimed(m: Measurement, ch: Channel, time_channel: str | None) -> tuple[Channel, int]:
    """MDF with --time-channel: that channel's values (s; from 1e9 on since the epoch) as the
    samples' times, sample for sample. Returns the channel and its start (ns)."""
    if m.format != "mdf4" or time_channel is None:
        return ch, m.start_ns
    if time_channel not in m.units:
        raise ChannelError(f"{m.path}: no channel {time_channel!r} (--time-channel); channels: "
                           f"{', '.join(m.units)}")
    tc = m.channel(time_channel)
    if tc.values.size != ch.values.size:
        raise ChannelError(f"{m.path}: --time-channel {time_channel} has {tc.values.size} samples, "
                           f"{ch.name} {ch.values.size}; they must be of one group")
    ns = np.rint(tc.values * 1e9).astype(np.int64)
    start = m.start_ns
    if ns.size and ns[0] >= 1_000_000_000 * 1_000_000_000:  # absolute times
        start, ns = int(ns[0]), ns - ns[0]
    return Channel(ch.name, ch.unit, ns, ch.values), start


def _hub_on(fly_ns: np.ndarray, hub: Channel, scale: float) -> tuple[np.ndarray, np.ndarray, bool]:
    """The hub speed (rad/s) at the flywheel's instants where its good samples cover them."""
    good = np.isfinite(hub.values)
    t, v = hub.t_ns[good], hub.values[good] * scale
    if np.array_equal(hub.t_ns, fly_ns) and good.all():
        return np.ones(fly_ns.size, dtype=bool), v, False
    if t.size < 2:
        return np.zeros(fly_ns.size, dtype=bool), np.empty(0), True
    order = np.argsort(t, kind="stable")
    t, v = t[order], v[order]
    dt = np.diff(t)
    limit = 2 * float(np.median(dt)) if dt.size else 0.0
    j = np.searchsorted(t, fly_ns, side="right")  # t[j-1] <= fly < t[j]
    inside = (j > 0) & ((j < t.size) | (fly_ns == t[-1]))
    jj = np.clip(j, 1, t.size - 1)
    span = (t[jj] - t[jj - 1]).astype(np.float64)
    exact = np.isin(fly_ns, t)
    ok = inside & ((span <= limit) | exact)
    values = np.interp(fly_ns[ok].astype(np.float64), t.astype(np.float64), v)
    return ok, values, True


def import_measurement(path: str | Path, out: str | Path,
                       options: ImportOptions = ImportOptions()) -> dict[str, Any]:
    """Write the bag ``out`` from the measurement ``path``; the import summary."""
    m = read_measurement(path, options.time_channel)
    try:
        return _import(m, path, out, options)
    finally:
        m.close()


def _import(m: Measurement, path: str | Path, out: str | Path, options: ImportOptions) -> dict[str, Any]:
    fly_name = find_channel(m, options.flywheel, FLYWHEEL_PATTERNS, "flywheel speed",
                            "--channel-flywheel")
    assert fly_name is not None
    hub_name = find_channel(m, options.hub, HUB_PATTERNS, "clutch hub speed", "--channel-hub",
                            required=options.hub is not None)
    if hub_name == fly_name:
        hub_name = None
    fly, start_ns = _retimed(m, m.channel(fly_name), options.time_channel)
    fly_unit = unit_of(fly.name, fly.unit, options.units)
    if fly.values.size < 2:
        raise ChannelError(f"{m.path}: channel {fly.name!r} has fewer than two samples")
    counts = gaps(fly.values, fly.t_ns)
    keep = np.isfinite(fly.values)
    if keep.sum() < 2:
        raise ChannelError(f"{m.path}: channel {fly.name!r} has fewer than two finite samples")
    ns = start_ns + fly.t_ns[keep]
    omega = fly.values[keep] * SCALE[fly_unit]
    dt = np.diff(ns)
    rate = float(np.median(1e9 / dt[dt > 0])) if (dt > 0).any() else 0.0
    summary: dict[str, Any] = {
        "input": str(path), "format": m.format, "output_bag": str(out),
        "flywheel_channel": fly.name, "flywheel_unit": fly_unit,
        "hub_channel": hub_name, "start_ns": int(ns[0]), "start_source": m.start_source,
        "samples": int(ns.size), "duration_s": float(ns[-1] - ns[0]) * 1e-9, "rate_hz": rate,
        "nonuniform_intervals": int(np.sum(np.abs(dt - np.median(dt)) > 0.01 * np.median(dt))),
        "backward_stamps": int(np.sum(dt <= 0)), **counts,
        "flywheel": "kept on its own time base (NaN samples left out)",
    }
    topics = [Topic(FLYWHEEL_TOPIC, JOINT_STATE, SENSOR_DATA)]
    hub_rows: tuple[np.ndarray, np.ndarray] | None = None
    if hub_name is not None:
        hub, _ = _retimed(m, m.channel(hub_name), options.time_channel)
        hub_unit = unit_of(hub.name, hub.unit, options.units, "--units")
        ok, values, resampled = _hub_on(fly.t_ns[keep], hub, SCALE[hub_unit])
        hub_rows = (ns[ok], values) if ok.any() else None  # no topic without a message
        summary.update({"hub_unit": hub_unit, "hub_samples": int(ok.sum()),
                        "hub_uncovered": int((~ok).sum()),
                        "hub_nan_samples": int((~np.isfinite(hub.values)).sum()),
                        "hub": ("resampled onto the flywheel's stamps (linear)" if resampled
                                else "on the flywheel's time base already")})
        if hub_rows is not None:
            topics.append(Topic(HUB_TOPIC, JOINT_STATE, SENSOR_DATA))
    if m.info.get("duplicate_names"):
        summary["duplicate_names"] = m.info["duplicate_names"]
    custom = {"powertrain_sim.version": __version__,
              "powertrain_sim.import": json.dumps({k: v for k, v in summary.items()
                                                   if k != "output_bag"}, sort_keys=True)}
    with BagWriter(out, topics, custom_data=custom) as w:
        _write(w, FLYWHEEL_TOPIC, FLYWHEEL_JOINT, ns, omega)
        if hub_rows is not None:
            _write(w, HUB_TOPIC, HUB_JOINT, *hub_rows)
    if w.error:
        raise BagError(w.error)
    return summary


def _write(w: BagWriter, topic: str, joint: str, ns: np.ndarray, omega: np.ndarray) -> None:
    lay = JointStateLayout.build((joint,))
    n = ns.size
    for a in range(0, n, 20_000):  # one chunk a block: a long file never sits in memory twice
        b = min(n, a + 20_000)
        rows = lay.encode(ns[a:b], np.zeros((b - a, 1)), omega[a:b, None], np.zeros((b - a, 1)))
        w.write_many([topic], ns[a:b], rows)
        w.flush()


@contextmanager
def open_input(path: str | Path, options: ImportOptions = ImportOptions()) -> Iterator[Path]:
    """A bag for ``path``: the bag itself, or a measurement file imported into a temporary
    bag (named after the file, removed on leaving)."""
    p = Path(path)
    if not is_measurement(p):
        yield p
        return
    tmp = Path(tempfile.mkdtemp(prefix="ptsim-import-"))
    try:
        bag = tmp / p.stem
        import_measurement(p, bag, options)
        yield bag
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
