"""Parquet through pyarrow: a table with its stamps, units per field, provenance in the
schema metadata."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from .channels import ChannelError
from .table import Column, Table, split_label


def _pa() -> tuple:
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        raise ChannelError("Parquet needs pyarrow: pip install 'powertrain_sim[io]'") from None
    return pa, pq


def write_parquet(tab: Table, out: Path, metadata: Mapping[str, str], t0_ns: int) -> None:
    """Columns stamp_ns (int64), t_s (from ``t0_ns``), then the labels (``dtheta01_rad_s``);
    each field's metadata holds its unit, the schema's the provenance and the topic."""
    pa, pq = _pa()
    fields = [pa.field("stamp_ns", pa.int64(), metadata={"unit": "ns"}),
              pa.field("t_s", pa.float64(), metadata={"unit": "s"})]
    fields += [pa.field(c.label, pa.float64(), metadata={"unit": c.unit, "comment": c.comment})
               for c in tab.columns]
    schema = pa.schema(fields, metadata={**metadata, "topic": tab.topic})
    arrays = [pa.array(tab.stamps_ns, pa.int64()), pa.array(tab.t_s(t0_ns), pa.float64())]
    arrays += [pa.array(np.asarray(c.values, dtype=np.float64)) for c in tab.columns]
    pq.write_table(pa.Table.from_arrays(arrays, schema=schema), out)


def read_table(path: str | Path) -> tuple[Table, dict[str, str]]:
    """What ``write_parquet`` wrote: the table and the schema metadata."""
    _, pq = _pa()
    t = pq.read_table(path)
    meta = {k.decode(): v.decode() for k, v in (t.schema.metadata or {}).items()}
    cols = []
    for f in t.schema:
        if f.name in ("stamp_ns", "t_s"):
            continue
        unit = (f.metadata or {}).get(b"unit", b"").decode()
        cols.append(Column(split_label(f.name)[0] if unit else f.name, unit,
                           t.column(f.name).to_numpy()))
    return Table(meta.get("topic", ""), t.column("stamp_ns").to_numpy(), cols), meta
