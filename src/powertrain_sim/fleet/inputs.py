"""The bags of a fleet run: arguments (paths, globs) to bags with unique names, and the
vehicle and date of each from its path (``--vehicle-from``) or its metadata."""

from __future__ import annotations

import datetime as dt
import glob
import hashlib
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

#: custom_data keys of a bag's metadata.yaml read as the vehicle id, first found wins
VEHICLE_KEYS = ("vehicle_id", "vehicle", "powertrain_sim.vehicle_id", "powertrain_sim.vehicle")
GLOB_CHARS = set("*?[")


class FleetInputError(ValueError):
    """A bad argument of a fleet run (printed as one line, exit status 2)."""


@dataclass(frozen=True)
class BagRef:
    path: Path  # as found (absolute)
    name: str  # the folder of its results: DIR/bags/<name>
    vehicle: str | None  # from --vehicle-from, else None (the worker reads the metadata)
    date: str | None  # ISO date from --vehicle-from's group 'date', else None


def _bag_of(p: Path) -> Path:
    """A glob match inside a bag (its metadata.yaml or .mcap) stands for the bag."""
    if p.is_file() and (p.name == "metadata.yaml"
                        or (p.suffix == ".mcap" and (p.parent / "metadata.yaml").is_file())):
        return p.parent
    return p


def expand_inputs(args: list[str]) -> list[Path]:
    """Bags, in argument order, each once: a path as it is (a bag directory, .mcap, .mf4,
    .csv; whatever it holds, its row says so); a glob (quoted, for more bags than a command
    line holds; ``**`` recursive) its matches."""
    out: dict[Path, None] = {}
    for a in args:
        if GLOB_CHARS & set(a):
            hits = sorted(glob.glob(a, recursive=True))
            if not hits:
                raise FleetInputError(f"{a}: matches nothing")
            found = [Path(h) for h in hits]
        else:
            p = Path(a)
            if not p.exists():
                raise FleetInputError(f"{a}: no such file or directory")
            found = [p]
        for p in found:
            out.setdefault(_bag_of(p).resolve(), None)
    return list(out)


def compile_pattern(pattern: str | None) -> re.Pattern[str] | None:
    if pattern is None:
        return None
    try:
        rx = re.compile(pattern)
    except re.error as exc:
        raise FleetInputError(f"--vehicle-from {pattern!r}: {exc}") from None
    if "vehicle" not in rx.groupindex:
        raise FleetInputError(f"--vehicle-from {pattern!r}: needs a group (?P<vehicle>...)")
    return rx


def parse_date(text: str) -> str:
    """An ISO date (YYYY-MM-DD) from YYYY-MM-DD, YYYYMMDD or YYYY_MM_DD."""
    digits = re.sub(r"[-_/.]", "", text)
    try:
        return dt.datetime.strptime(digits[:8], "%Y%m%d").date().isoformat()
    except ValueError:
        raise FleetInputError(f"date {text!r} (from --vehicle-from): not YYYY-MM-DD or "
                              "YYYYMMDD") from None


def refs(paths: list[Path], pattern: str | None = None) -> list[BagRef]:
    """Names unique within the run: the bag's own name, with 8 hex of its path's hash where
    two bags share a name."""
    rx = compile_pattern(pattern)
    stems = [p.name for p in paths]
    out = []
    for p, stem in zip(paths, stems, strict=True):
        name = stem if stems.count(stem) == 1 else \
            f"{stem}-{hashlib.sha256(str(p).encode()).hexdigest()[:8]}"
        vehicle = date = None
        m = rx.search(p.as_posix()) if rx else None
        if m:
            vehicle = m.group("vehicle")
            if "date" in m.re.groupindex and m.group("date"):
                try:
                    date = parse_date(m.group("date"))
                except FleetInputError as exc:
                    raise FleetInputError(f"{p}: {exc}") from None
        out.append(BagRef(p, name, vehicle, date))
    return out


def vehicle_from_metadata(custom: dict[str, Any]) -> str | None:
    for k in VEHICLE_KEYS:
        if custom.get(k):
            return str(custom[k])
    return None
