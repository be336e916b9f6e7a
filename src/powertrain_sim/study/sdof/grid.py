"""Many sweeps over local cores: the rows of the formula study (Figs. 13-17, Table 3C).

``run_grid`` runs each ``SweepCase`` over the local cores (``pool.run_parallel``) and
returns one ``GridRow`` per run: the numerical Emax and Omega_p beside Eqs. (46)-(48) in
both groupings, with the relative errors.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from typing import Any

from ...pool import run_parallel
from .cases import SweepCase
from .formulas import emax_formula, omega_p_formula
from .sweep import run_sweep


@dataclass(frozen=True)
class GridRow:
    case: int
    direction: str
    eta: float
    Tp: float
    Th: float
    zeta: float
    alpha: float
    Emax: float
    Omega_p: float
    Emax_formula: float  # Eq. (46)
    Omega_p_formula: float  # Eqs. (47)/(48), grouping "outside"
    Omega_p_formula_inside: float  # the alternative grouping

    @property
    def Emax_error(self) -> float:
        return self.Emax_formula / self.Emax - 1.0

    @property
    def Omega_p_error(self) -> float:
        return self.Omega_p_formula / self.Omega_p - 1.0

    @property
    def Omega_p_error_inside(self) -> float:
        return self.Omega_p_formula_inside / self.Omega_p - 1.0

    def to_json(self) -> dict[str, Any]:
        return {**asdict(self), "Emax_error": self.Emax_error,
                "Omega_p_error": self.Omega_p_error,
                "Omega_p_error_inside": self.Omega_p_error_inside}


def _row(job: tuple[int, SweepCase]) -> GridRow:
    n, c = job
    r = run_sweep(c.params, c.alpha)
    p = c.params
    return GridRow(n, c.direction, p.eta, p.Tp, p.Th, p.zeta, c.alpha, r.Emax, r.Omega_p,
                   emax_formula(p, c.alpha), omega_p_formula(p, c.alpha, "outside"),
                   omega_p_formula(p, c.alpha, "inside"))


def run_grid(jobs: Sequence[tuple[int, SweepCase]],
             progress: Callable[[float, float], None] | None = None) -> list[GridRow]:
    """Sweep every (case number, run) in parallel; rows in the order of ``jobs``."""
    return run_parallel(_row, jobs, chunksize=4, progress=progress)
