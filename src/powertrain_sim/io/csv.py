"""CSV measurements in, tables out.

Reading: UTF-8, else Latin-1 (a Windows logger's cp1252); ``#`` lines are comments; the
separator is the one of ``,``, ``;`` and tab that splits the header into the most fields
(with ``;``, a decimal comma is read as a point); a second row with no number in it is a
row of units. The time column is ``--time-channel`` or the first of ``stamp_ns``, ``t_s``,
``t``, ``time``, ``timestamp``, ``zeit`` (any name starting with time or zeit), in s unless its name or unit
says ms, us or ns. Times that are ISO 8601 date-times, or numbers from 1e9 s (2001-09-09)
on, are absolute (since the epoch); smaller numbers are relative, and placed on the
synthetic bags' epoch (2026-01-01T00:00Z + t). Empty cells, ``nan`` and ``NaN`` are NaN.
Times are read exactly (decimal to int64 ns).

Writing: ``# key: value`` lines (the provenance), then a header of column labels with
their units (``dtheta01_rad_s``), comma separated, values as the shortest text that reads
back the same float.
"""

from __future__ import annotations

import csv as _csv
import datetime as dt
import io as _io
from collections.abc import Mapping, Sequence
from decimal import Decimal, InvalidOperation
from pathlib import Path

import numpy as np

from .channels import Channel, ChannelError, Measurement, normalise
from .table import Column, Table, split_label

SYNTH_EPOCH_NS = 1_767_225_600 * 1_000_000_000  # offline.SYNTH_EPOCH_NS (no import upwards)
TIME_NAMES = ("stamp_ns", "t_s", "t", "time", "time_s", "timestamp", "t_ms", "time_ms", "zeit",
              "zeit_s")
ABSOLUTE_FROM_S = 1_000_000_000  # numbers from here on (s) are times since the epoch
_SCALE_NS = {"s": 1_000_000_000, "ms": 1_000_000, "us": 1_000, "ns": 1}


def _delimiter(header: str) -> str:
    return max((",", ";", "\t"), key=lambda d: len(next(_csv.reader([header], delimiter=d))))


def _number(text: str, decimal_comma: bool) -> float:
    s = text.strip()
    if not s:
        return float("nan")
    if decimal_comma:
        s = s.replace(",", ".")
    return float(s)


def _is_number(text: str, decimal_comma: bool) -> bool:
    try:
        _number(text, decimal_comma)
        return bool(text.strip())
    except ValueError:
        return False


def _time_scale(name: str, unit: str) -> int:
    for key in (unit.strip().lower(), normalise(name).rsplit("_", 1)[-1]):
        if key in _SCALE_NS:
            return _SCALE_NS[key]
    return _SCALE_NS["s"]


def _iso_ns(text: str) -> int:
    when = dt.datetime.fromisoformat(text.strip().replace("Z", "+00:00"))
    if when.tzinfo is None:
        when = when.replace(tzinfo=dt.UTC)  # a logger's local time without zone: taken as UTC
    whole = int((when - dt.datetime(1970, 1, 1, tzinfo=dt.UTC)) // dt.timedelta(microseconds=1))
    return whole * 1000


def _times_ns(cells: Sequence[str], scale: int, decimal_comma: bool,
              path: str, name: str) -> tuple[np.ndarray, bool]:
    """Exact int64 ns of the time cells, and whether they are absolute."""
    out = np.empty(len(cells), dtype=np.int64)
    first = cells[0].strip() if cells else ""
    if first and not _is_number(first, decimal_comma):
        try:
            for i, c in enumerate(cells):
                out[i] = _iso_ns(c)
        except ValueError:
            raise ChannelError(f"{path}: time column {name!r}, row {i + 1}: {c!r} is neither a "
                               "number nor an ISO 8601 date-time") from None
        return out, True
    try:
        for i, c in enumerate(cells):
            s = c.strip().replace(",", ".") if decimal_comma else c.strip()
            out[i] = int((Decimal(s) * scale).to_integral_value())
    except (InvalidOperation, ValueError, OverflowError):
        raise ChannelError(f"{path}: time column {name!r}, row {i + 1}: {c!r} is not a time") from None
    return out, bool(out.size) and int(out[0]) >= ABSOLUTE_FROM_S * 1_000_000_000


def read_csv(path: str | Path, time_channel: str | None = None) -> Measurement:
    """The columns of a CSV measurement (see the module doc); ChannelError on bad input."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise ChannelError(f"{path}: cannot read ({exc.strerror})") from None
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError:  # loggers on Windows write cp1252 (°C, µs): Latin-1 reads
        text = data.decode("latin-1")  # every byte, and the names and numbers are ASCII
    lines = [ln for ln in text.splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    if len(lines) < 3:
        raise ChannelError(f"{path}: need a header and at least two rows")
    delim = _delimiter(lines[0])
    decimal_comma = delim == ";"
    rows = list(_csv.reader(lines, delimiter=delim))
    names = [c.strip() for c in rows[0]]
    if len(names) < 2 or len(set(names)) != len(names) or "" in names:
        raise ChannelError(f"{path}: the header must name two or more distinct columns "
                           f"(read {names} with separator {delim!r})")
    units = [""] * len(names)
    body = rows[1:]
    if not any(_is_number(c, decimal_comma) for c in body[0]) and any(
            _is_number(c, decimal_comma) for c in body[1]):
        units, body = [c.strip() for c in body[0]], body[1:]  # a row of units
    for i, r in enumerate(body):
        if len(r) != len(names):
            raise ChannelError(f"{path}: data row {i + 1} has {len(r)} fields, the header "
                               f"{len(names)}")
    if time_channel is not None:
        if time_channel not in names:
            raise ChannelError(f"{path}: no column {time_channel!r} (--time-channel); columns: "
                               f"{', '.join(names)}")
        ti = names.index(time_channel)
    else:
        norm = [normalise(n) for n in names]
        found = [norm.index(k) for k in TIME_NAMES if k in norm] or \
            [i for i, n in enumerate(norm) if n.startswith(("time", "zeit"))]
        if not found:
            raise ChannelError(f"{path}: no time column (looked for {', '.join(TIME_NAMES)}); "
                               f"name it with --time-channel; columns: {', '.join(names)}")
        ti = found[0]
    cols = list(zip(*body, strict=True))
    t_ns, absolute = _times_ns(cols[ti], _time_scale(names[ti], units[ti]), decimal_comma,
                               str(path), names[ti])
    start = int(t_ns[0]) if absolute else SYNTH_EPOCH_NS
    if absolute:
        t_ns = t_ns - start
    values: dict[str, np.ndarray] = {}
    unit_of = {n: u for i, (n, u) in enumerate(zip(names, units, strict=True)) if i != ti}

    def load(name: str) -> Channel:
        if name not in values:
            i = names.index(name)
            try:
                values[name] = np.array([_number(c, decimal_comma) for c in cols[i]])
            except ValueError:
                bad = next(c for c in cols[i] if not _is_number(c, decimal_comma) and c.strip())
                raise ChannelError(f"{path}: column {name!r} holds {bad!r}, not a number") from None
        return Channel(name, unit_of[name], t_ns, values[name])

    source = (f"absolute times in column {names[ti]!r}" if absolute
              else f"relative times in column {names[ti]!r} from the synthetic epoch 2026-01-01")
    return Measurement(str(path), "csv", unit_of, start, source, load,
                       {"separator": delim, "time_column": names[ti]})


# --- tables out ------------------------------------------------------------------------------

def _meta_lines(metadata: Mapping[str, str]) -> str:
    return "".join(f"# {k}: {str(v).replace(chr(10), ' ')}\n" for k, v in metadata.items())


def write_csv(tab: Table, out: Path, metadata: Mapping[str, str], t0_ns: int) -> None:
    """One table: ``#`` provenance lines, header, rows (stamp_ns, t_s, then the columns)."""
    buf = _io.StringIO()
    buf.write(_meta_lines({**metadata, "topic": tab.topic}))
    buf.write(",".join(["stamp_ns", "t_s", *(c.label for c in tab.columns)]) + "\n")
    values = np.column_stack([tab.t_s(t0_ns), *(c.values for c in tab.columns)]).tolist()
    for ns, row in zip(tab.stamps_ns.tolist(), values, strict=True):  # Python floats: repr is
        buf.write(f"{ns},{','.join(map(repr, row))}\n")  # the shortest exact text
    out.write_text(buf.getvalue(), encoding="utf-8")


def read_table(path: str | Path) -> tuple[Table, dict[str, str]]:
    """What ``write_csv`` wrote: the table and its ``#`` metadata."""
    meta: dict[str, str] = {}
    rows: list[str] = []
    for ln in Path(path).read_text(encoding="utf-8").splitlines():
        if ln.startswith("# "):
            k, _, v = ln[2:].partition(": ")
            meta[k] = v
        elif ln.strip():
            rows.append(ln)
    head = rows[0].split(",")
    data = [r.split(",") for r in rows[1:]]
    stamps = np.array([int(r[0]) for r in data], dtype=np.int64)
    cols = [Column(*split_label(lab), np.array([float(r[j]) for r in data]))
            for j, lab in enumerate(head) if j >= 2]
    return Table(meta.get("topic", ""), stamps, cols), meta
