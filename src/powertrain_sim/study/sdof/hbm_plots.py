"""Fig. 12: harmonic balance against the slow numerical sweep (matplotlib, Agg, files only).

Kept apart from the analysis modules so that they never import matplotlib.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from .hbm_sweep import SweepAgreement, compare_cases


def plot_fig12(runs: Sequence[SweepAgreement], path: Path, cols: int = 3) -> Path:
    """One panel per run: sweep envelope, HBM through the same Hilbert envelope, Eq. (45)."""
    rows = math.ceil(len(runs) / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4.6 * cols, 3.4 * rows), squeeze=False)
    for ax, r in zip(axes.flat, runs, strict=False):
        ax.plot(r.branch_omega, r.branch_E, color="0.75", lw=2.5, label="HBM branch, Eq. (45)")
        ax.plot(r.omega, r.E_sweep, color="tab:blue" if r.direction == "up" else "tab:red", lw=0.8,
                label=f"sweep, Hilbert ($\\alpha$ = {r.alpha:g})")
        ax.plot(r.omega, r.E_hbm_hilbert, "k--", lw=0.8, label="HBM response, Hilbert")
        ax.plot(r.omega, r.E_eq45, color="tab:orange", lw=1.2, label="HBM on sweep path, Eq. (45)")
        ax.set(title=f"Case {r.case}, run-{r.direction}: max|dE|/Emax = "
                     f"{r.max_rel_diff_hilbert:.2f} (Hilbert), {r.max_rel_diff_eq45:.2f} (45)",
               xlabel=r"$\Omega_0 + \alpha t$", ylabel="E")
        ax.title.set_fontsize(9)
        ax.grid(alpha=0.3)
    for ax in list(axes.flat)[len(runs):]:
        ax.axis("off")
    axes.flat[0].legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return path


def fig12(out_dir: Path | str, runs: Sequence[SweepAgreement] | None = None) -> Path:
    """Writes OUT_DIR/fig12.png for Cases 6-9 (computed in parallel unless runs are given)."""
    runs = compare_cases() if runs is None else runs
    return plot_fig12(runs, Path(out_dir) / "fig12.png")
