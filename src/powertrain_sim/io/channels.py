"""Measured channels, whatever the file: finding the flywheel and hub speeds by name, their
units, and the time base (int64 ns from the file's start).

A file reader (``mdf.read_mdf``, ``csv.read_csv``) yields a ``Measurement``: its channels'
names and units, a start time (ns since the epoch) and each channel's samples on its own
time base. Nothing here decides the bag layout (``importer``).
"""

from __future__ import annotations

import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

RPM = 2.0 * np.pi / 60.0  # rad/s per rpm

#: default search for the flywheel speed, in order: a normalised name (``normalise``) that
#: holds one of these; position/angle channels are left out
FLYWHEEL_PATTERNS = ("omega0", "flywheel", "engine_speed", "enginespeed", "eng_speed", "engspeed",
                     "n_eng", "neng", "n_mot", "crank_speed", "crankshaft_speed")
#: the measured clutch hub (input shaft) speed, if the file has one
HUB_PATTERNS = ("clutch_hub", "hub_speed", "omega1", "input_shaft_speed", "n_in", "gearbox_input")
#: words that mark an angle, not a speed
NOT_SPEED = ("position", "angle", "theta", "pos", "deg", "accel")
#: the unit by its spelling (a channel's unit, or a name's suffix)
UNITS: dict[str, str] = {
    "rpm": "rpm", "1/min": "rpm", "min-1": "rpm", "min^-1": "rpm", "u/min": "rpm", "r/min": "rpm",
    "rev/min": "rpm", "rad/s": "rad_s", "rad_s": "rad_s", "rad s-1": "rad_s", "rad/sec": "rad_s",
}
SCALE = {"rpm": RPM, "rad_s": 1.0}


class ChannelError(ValueError):
    """A channel not found, ambiguous or unusable: one line naming what is there."""


@dataclass(frozen=True)
class Channel:
    """One channel's samples: times (int64 ns from the measurement's start) and values."""

    name: str
    unit: str
    t_ns: np.ndarray
    values: np.ndarray


@dataclass
class Measurement:
    """A measurement file: channel names with their units, where it starts (ns since the
    epoch; ``start_source`` says where that came from) and a loader for each channel."""

    path: str
    format: str  # "mdf4" | "csv"
    units: dict[str, str]  # channel name -> unit as the file spells it ("" if none)
    start_ns: int
    start_source: str
    load: Callable[[str], Channel]
    info: dict[str, object] = field(default_factory=dict)
    close: Callable[[], None] = lambda: None  # the file, where the reader keeps it open

    def channel(self, name: str) -> Channel:
        return self.load(name)


def normalise(name: str) -> str:
    """``ClutchHubSpeed [rpm]`` -> ``clutch_hub_speed_rpm``: camel case split, lower case,
    every run of other characters one ``_``."""
    split = re.sub(r"(?<=[a-z0-9])(?=[A-Z])", "_", name)
    return re.sub(r"[^0-9a-z]+", "_", split.lower()).strip("_")


def _listing(names: Sequence[str]) -> str:
    shown = ", ".join(names[:40])
    return shown + (f", ... ({len(names)} in all)" if len(names) > 40 else "")


def find_channel(m: Measurement, wanted: str | None, patterns: Sequence[str], what: str,
                 flag: str, required: bool = True) -> str | None:
    """The channel named ``wanted`` (exactly, else case-insensitively), or the default search:
    the first pattern that some speed channel's normalised name holds; several matches prefer
    one with a speed word, else it is an error that lists them."""
    names = list(m.units)
    if wanted is not None:
        if wanted in m.units:
            return wanted
        folded = [n for n in names if n.lower() == wanted.lower()]
        if len(folded) == 1:
            return folded[0]
        raise ChannelError(f"{m.path}: no channel {wanted!r} ({flag}); channels: {_listing(names)}")
    speedy = [n for n in names if not any(w in normalise(n) for w in NOT_SPEED)]
    for pat in patterns:
        hits = [n for n in speedy if pat in normalise(n)]
        if len(hits) > 1:
            words = [n for n in hits if re.search(r"speed|velocity|omega|rpm|n_", normalise(n))]
            hits = words if words else hits
        if len(hits) == 1:
            return hits[0]
        if hits:
            raise ChannelError(f"{m.path}: several {what} channels ({', '.join(hits)}); name one "
                               f"with {flag}")
    if not required:
        return None
    raise ChannelError(f"{m.path}: no {what} channel found by name (looked for "
                       f"{', '.join(patterns)}); name one with {flag}; channels: {_listing(names)}")


def unit_of(name: str, unit: str, given: str | None, flag: str = "--units") -> str:
    """'rpm' or 'rad_s': ``given`` if set, else the channel's unit, else its name's suffix."""
    if given is not None:
        return given
    key = unit.strip().lower()
    if key in UNITS:
        return UNITS[key]
    low = name.strip().lower()
    for spelled, u in sorted(UNITS.items(), key=lambda kv: -len(kv[0])):
        if low.endswith((f"_{spelled}", f"[{spelled}]", f"({spelled})", f" {spelled}")):
            return u
    if low.endswith(("rpm", "_rad_s")):
        return "rpm" if low.endswith("rpm") else "rad_s"
    raise ChannelError(f"channel {name!r}: unit {unit.strip() or 'not given'} is neither rpm nor "
                       f"rad/s; say which with {flag} rpm|rad_s")


def gaps(values: np.ndarray, t_ns: np.ndarray) -> dict[str, float | int]:
    """NaN (and inf) samples, how many runs they form, and the longest run's span (s): the
    time from the last good sample before it to the first good one after."""
    bad = ~np.isfinite(values)
    if not bad.any():
        return {"nan_samples": 0, "nan_gaps": 0, "longest_gap_s": 0.0}
    edges = np.diff(np.concatenate([[0], bad.astype(np.int8), [0]]))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)  # [start, end)
    spans = []
    for a, b in zip(starts, ends, strict=True):
        lo = t_ns[a - 1] if a > 0 else t_ns[a]
        hi = t_ns[b] if b < t_ns.size else t_ns[b - 1]
        spans.append(int(hi - lo))
    return {"nan_samples": int(bad.sum()), "nan_gaps": int(starts.size),
            "longest_gap_s": max(spans) * 1e-9}
