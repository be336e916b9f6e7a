"""ASAM MDF4 (.mf4) through asammdf: a measurement read as channels, and tables written as
one channel group per table.

Reading: every channel but the masters (time channels) is listed; a channel's samples come
on its own group's master (s from the header's start time, which MDF4 keeps in ns). A
name that occurs in several groups is taken from the first group that has it (the import
summary lists such names, ``duplicate_names``).
Writing: one channel group per table (the group's comment names the topic), the master in
s from the header's start time, each channel's unit in its unit field, the provenance
lines in the header comment.
"""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .channels import Channel, ChannelError, Measurement
from .table import Table


def _mdf() -> Any:
    try:
        import asammdf
    except ImportError:  # the optional extra
        raise ChannelError("MDF4 needs asammdf: pip install 'powertrain_sim[io]'") from None
    return asammdf


def read_mdf(path: str | Path) -> Measurement:
    """The channels of an MDF4 (or MDF3) file; ChannelError for a file asammdf cannot open."""
    asammdf = _mdf()
    path = Path(path)
    try:
        mdf = asammdf.MDF(path)
    except Exception as exc:  # asammdf raises many types for a broken file
        raise ChannelError(f"{path}: not a readable MDF file ({_why(exc)})") from None
    where: dict[str, tuple[int, int]] = {}
    units: dict[str, str] = {}
    duplicates: list[str] = []
    for gi, group in enumerate(mdf.groups):
        master = mdf.masters_db.get(gi)
        for ci, ch in enumerate(group.channels):
            if ci == master or ch.name in ("", None):
                continue
            if ch.name in where:
                duplicates.append(ch.name)
                continue
            where[ch.name] = (gi, ci)
            units[ch.name] = str(getattr(ch, "unit", "") or "")
    start_ns = int(mdf.header.abs_time)

    def load(name: str) -> Channel:
        gi, ci = where[name]
        try:
            sig = mdf.get(group=gi, index=ci, raw=False)
        except Exception as exc:
            raise ChannelError(f"{path}: cannot read channel {name!r} ({_why(exc)})") from None
        values = np.asarray(sig.samples)
        if values.dtype.kind not in "fiub" or values.ndim != 1:
            raise ChannelError(f"{path}: channel {name!r} is not a numeric scalar channel")
        t_ns = np.rint(np.asarray(sig.timestamps, dtype=np.float64) * 1e9).astype(np.int64)
        return Channel(name, units[name], t_ns, values.astype(np.float64))

    info: dict[str, object] = {"groups": len(mdf.groups)}
    if duplicates:
        info["duplicate_names"] = sorted(set(duplicates))
    return Measurement(str(path), "mdf4", units, start_ns, "MDF header start time", load, info,
                       mdf.close)


def header_text(mdf: Any) -> str:
    """The header comment's text (MDF4 wraps it in <HDcomment><TX>)."""
    raw = str(mdf.header.comment or "")
    try:
        tx = ET.fromstring(raw).find("TX")
        return tx.text or "" if tx is not None else raw
    except ET.ParseError:
        return raw


def write_mdf(tables: Sequence[Table], out: Path, metadata: Mapping[str, str], start_ns: int) -> None:
    """One channel group per table; the master in s from ``start_ns`` (the header's start)."""
    asammdf = _mdf()
    mdf = asammdf.MDF(version="4.10")
    mdf.header.abs_time = int(start_ns)
    mdf.header.comment = json.dumps(dict(metadata), indent=1, sort_keys=True)
    for tab in tables:
        t = (tab.stamps_ns - start_ns) * 1e-9
        sigs = [asammdf.Signal(np.ascontiguousarray(col.values), t, name=col.name, unit=col.unit,
                               comment=col.comment) for col in tab.columns]
        if sigs:
            mdf.append(sigs, comment=tab.topic)
    mdf.save(out, overwrite=True)
    mdf.close()


def read_tables(path: str | Path) -> tuple[dict[str, Table], dict[str, str], int]:
    """What ``write_mdf`` wrote: the tables by topic, the metadata, the start (ns)."""
    from .table import Column

    asammdf = _mdf()
    mdf = asammdf.MDF(path)
    start = int(mdf.header.abs_time)
    out: dict[str, Table] = {}
    for gi, group in enumerate(mdf.groups):
        master = mdf.masters_db.get(gi)
        cols, stamps = [], None
        for ci, ch in enumerate(group.channels):
            if ci == master:
                continue
            sig = mdf.get(group=gi, index=ci)
            stamps = start + np.rint(np.asarray(sig.timestamps) * 1e9).astype(np.int64)
            cols.append(Column(ch.name, str(sig.unit), np.asarray(sig.samples, dtype=np.float64)))
        topic = str(group.channel_group.comment)
        out[topic] = Table(topic, stamps if stamps is not None else np.empty(0, np.int64), cols)
    meta = json.loads(header_text(mdf))
    mdf.close()
    return out, meta, start


def _why(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return text[0] if text else exc.__class__.__name__
