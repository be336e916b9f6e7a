"""Harmonic balance against the numerical slow sweep, Cases 6-9 (Fig. 12).

For one run of Table 3 the HBM branch is traced over the sweep's range and read off along
the path the sweep follows (``hbm.on_sweep_path``: jumps at folds). Two comparisons with the
sweep's Hilbert envelope E_sweep(t) = theta_m + |H[theta - theta_m]|:

- Eq. (45), as the paper draws it: E45(Omega(t)) = Theta0 + sqrt(sum a_n^2 + b_n^2).
- like for like: the Hilbert envelope about theta_m of the quasi-stationary HBM response
  Theta(Omega(t)) at the sweep's phase psi(t). The analytic signal of sin(n psi) is
  -i e^{i n psi} and of cos(n psi) e^{i n psi}, so (Bedrosian, slowly varying coefficients)
  E_H(t) = theta_m + |Theta0 - theta_m + sum_n (b_n - i a_n) e^{i n psi(t)}|. Eq. (45)
  differs from a Hilbert envelope about theta_m wherever the mean Theta0 drifts from theta_m
  (the asymmetric stiffness of Cases 6-7) or several harmonics beat; E_H does not.

Reported: max (and, for E_H, rms) over the sweep of |E_hbm - E_sweep| / max E_sweep and the
peaks Emax, Omega_p of each. The sweep rate can be overridden to show that the gap closes as alpha -> 0.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from ...pool import run_parallel
from .cases import SweepCase, case
from .hbm import Fold, HbmOptions, continuation, on_sweep_path
from .sweep import run_sweep

FIG12_CASES: tuple[int, ...] = (6, 7, 8, 9)
GRID_POINTS = 600  # frequencies at which the HBM is solved along the sweep path


@dataclass(frozen=True)
class SweepAgreement:
    """HBM vs sweep for one run; the arrays (over the sweep's samples) are for the plot."""

    case: int
    direction: str
    alpha: float
    n_max: int
    Emax_sweep: float
    Omega_p_sweep: float
    Emax_eq45: float
    Omega_p_eq45: float
    Emax_hbm_hilbert: float
    Omega_p_hbm_hilbert: float
    max_rel_diff_eq45: float  # max |E45 - E_sweep| / Emax_sweep
    max_rel_diff_hilbert: float  # max |E_hbm_hilbert - E_sweep| / Emax_sweep
    rms_rel_diff_hilbert: float  # rms of the same over the sweep (a jump weighs little)
    folds: tuple[Fold, ...]
    omega: np.ndarray  # Omega(t) of the sweep samples
    E_sweep: np.ndarray
    E_eq45: np.ndarray
    E_hbm_hilbert: np.ndarray
    branch_omega: np.ndarray  # the whole traced branch (unstable parts included)
    branch_E: np.ndarray

    def to_json(self) -> dict[str, Any]:
        return {"case": self.case, "direction": self.direction, "alpha": self.alpha,
                "n_max": self.n_max, "Emax_sweep": self.Emax_sweep,
                "Omega_p_sweep": self.Omega_p_sweep, "Emax_eq45": self.Emax_eq45,
                "Omega_p_eq45": self.Omega_p_eq45, "Emax_hbm_hilbert": self.Emax_hbm_hilbert,
                "Omega_p_hbm_hilbert": self.Omega_p_hbm_hilbert,
                "max_rel_diff_eq45": self.max_rel_diff_eq45,
                "max_rel_diff_hilbert": self.max_rel_diff_hilbert,
                "rms_rel_diff_hilbert": self.rms_rel_diff_hilbert,
                "folds": [f.to_json() for f in self.folds]}


def _hilbert_envelope(coef: np.ndarray, psi: np.ndarray, theta_m: float) -> np.ndarray:
    """theta_m + |analytic signal of theta - theta_m|, one coefficient row [c0, a1, b1, ...] per
    sample: theta_m + |c0 - theta_m + sum_n (b_n - i a_n) e^{i n psi}|."""
    z = (coef[:, 0] - theta_m).astype(complex)
    for n in range(1, (coef.shape[1] - 1) // 2 + 1):
        z += (coef[:, 2 * n] - 1j * coef[:, 2 * n - 1]) * np.exp(1j * n * psi)
    return theta_m + np.abs(z)


def compare(run: SweepCase, case_number: int, options: HbmOptions | None = None,
            alpha: float | None = None) -> SweepAgreement:
    """HBM (n_max of the run unless options say otherwise) against ``run_sweep`` for one run,
    at the run's sweep rate or at ``alpha`` (same direction)."""
    opts = options or HbmOptions(n_max=run.n_max or HbmOptions().n_max)
    p = run.params
    rate = run.alpha if alpha is None else abs(alpha) * (1.0 if run.direction == "up" else -1.0)
    sweep = run_sweep(p, rate)
    lo, hi = sorted((sweep.omega_start, sweep.omega_end))
    branch = continuation(p, lo, hi, opts)
    grid = np.linspace(lo, hi, GRID_POINTS)
    pts = on_sweep_path(p, branch, grid, run.direction, opts)
    coefs = np.array([q.coefficients for q in pts])

    w, t = np.asarray(sweep.omega), np.asarray(sweep.t)
    coef_t = np.column_stack([np.interp(w, grid, c) for c in coefs.T])
    psi = sweep.omega_start * t + 0.5 * rate * t * t  # the sweep starts at phase 0
    e_hil = _hilbert_envelope(coef_t, psi, p.theta_m)
    e45 = np.interp(w, grid, [q.envelope for q in pts])
    e_sw = np.asarray(sweep.envelope)
    k45, kh = int(np.argmax(e45)), int(np.argmax(e_hil))
    return SweepAgreement(
        case=case_number, direction=run.direction, alpha=rate, n_max=opts.n_max,
        Emax_sweep=sweep.Emax, Omega_p_sweep=sweep.Omega_p,
        Emax_eq45=float(e45[k45]), Omega_p_eq45=float(w[k45]),
        Emax_hbm_hilbert=float(e_hil[kh]), Omega_p_hbm_hilbert=float(w[kh]),
        max_rel_diff_eq45=float(np.max(np.abs(e45 - e_sw)) / sweep.Emax),
        max_rel_diff_hilbert=float(np.max(np.abs(e_hil - e_sw)) / sweep.Emax),
        rms_rel_diff_hilbert=float(np.sqrt(np.mean((e_hil - e_sw) ** 2)) / sweep.Emax),
        folds=branch.folds, omega=w, E_sweep=e_sw, E_eq45=e45, E_hbm_hilbert=e_hil,
        branch_omega=branch.omega, branch_E=branch.envelope)


def _compare_job(job: tuple[int, SweepCase]) -> SweepAgreement:
    return compare(job[1], job[0])


def fig12_runs(cases: tuple[int, ...] = FIG12_CASES) -> list[tuple[int, SweepCase]]:
    """(case, run) for every run of the cases, in Table 3's directions (6 up, 7 down, 8-9 both)."""
    return [(n, r) for n in cases for r in case(n)]


def compare_cases(cases: tuple[int, ...] = FIG12_CASES, workers: int | None = None,
                  progress: Callable[[float, float], None] | None = None) -> list[SweepAgreement]:
    """``compare`` for every run of the cases, in parallel over the local cores;
    ``progress(done, total)`` as runs finish."""
    return run_parallel(_compare_job, fig12_runs(cases), workers=workers, progress=progress)
