"""The exported tables: one per topic (or one wide table), columns with SI units.

A ``Column`` is a quantity's name (``dtheta01``), its unit as MDF writes it (``rad/s``) and
its values; ``label`` is the name with the unit spelt into it (``dtheta01_rad_s``), as
Parquet and CSV columns are named. Every table has its stamps (int64 ns since the epoch).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

#: units as MDF spells them -> as a column name spells them
SUFFIX = {"rad": "rad", "rad/s": "rad_s", "m": "m", "m/s": "m_s", "N m": "N_m", "N": "N",
          "%": "pct", "s": "s", "rpm": "rpm", "1": "", "": ""}
UNIT_OF_SUFFIX = {v: k for k, v in SUFFIX.items() if v}


@dataclass(frozen=True)
class Column:
    name: str
    unit: str
    values: np.ndarray
    comment: str = ""

    @property
    def label(self) -> str:
        suffix = SUFFIX.get(self.unit, self.unit.replace("/", "_").replace(" ", "_"))
        return f"{self.name}_{suffix}" if suffix else self.name


@dataclass(frozen=True)
class Table:
    topic: str  # the bag topic it comes from ("wide" for the wide table)
    stamps_ns: np.ndarray
    columns: list[Column] = field(default_factory=list)

    @property
    def slug(self) -> str:
        """The topic as a file name: ``/driveline/clutch`` -> ``driveline_clutch``."""
        return self.topic.strip("/").replace("/", "_") or "table"

    def t_s(self, t0_ns: int) -> np.ndarray:
        return (self.stamps_ns - t0_ns) * 1e-9


def split_label(label: str) -> tuple[str, str]:
    """``theta01_dot_pp_rad_s`` -> (``theta01_dot_pp``, ``rad/s``); no known suffix: unitless."""
    for suffix in sorted(UNIT_OF_SUFFIX, key=len, reverse=True):
        if label.endswith("_" + suffix):
            return label[: -len(suffix) - 1], UNIT_OF_SUFFIX[suffix]
    return label, ""
