"""Figures of the SDOF study (Figs. 8-11, 13-17): matplotlib, Agg backend, files only.

Kept apart from the analysis modules so that they never import matplotlib.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from .spectra import OMEGA_MAX, spectrogram
from .sweep import SweepResult


def _spectrogram_axes(ax: plt.Axes, r: SweepResult, title: str) -> None:
    big, w, mag = spectrogram(r)
    db = 20.0 * np.log10(np.maximum(mag, mag.max() * 1e-4))
    ax.pcolormesh(big, w, db, shading="auto", cmap="viridis")
    lo, hi = sorted((r.omega_start, r.omega_end))
    grid = np.array([lo, hi])
    for q in (0.5, 1.0, 2.0, 3.0):
        ax.plot(grid, q * grid, "w--", lw=0.6)
    ax.axhline(1.0, color="w", lw=0.6, ls=":")  # omega1 = 1, the paper's reference line
    ax.set(xlim=(lo, hi), ylim=(0.0, OMEGA_MAX), title=title,
           xlabel=r"$\Omega_0 + \alpha t$", ylabel=r"$\omega$")


def plot_spectrograms(runs: Sequence[tuple[str, SweepResult]], path: Path, cols: int = 2) -> Path:
    """Figs. 9-11: one spectrogram per (title, run), dashed lines q (Omega0 + alpha t)."""
    rows = math.ceil(len(runs) / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(5 * cols, 3.6 * rows), squeeze=False)
    for ax, (title, r) in zip(axes.flat, runs, strict=False):
        _spectrogram_axes(ax, r, title)
    for ax in list(axes.flat)[len(runs):]:
        ax.axis("off")
    return _save(fig, path)


def plot_envelopes(pairs: Sequence[tuple[str, Sequence[tuple[str, SweepResult]]]],
                   path: Path) -> Path:
    """Fig. 8: envelope against Omega and the phase plane, one row per (title, runs)."""
    fig, axes = plt.subplots(len(pairs), 2, figsize=(10, 3.6 * len(pairs)), squeeze=False)
    for (title, runs), (ax_e, ax_p) in zip(pairs, axes, strict=True):
        for label, r in runs:
            line, = ax_e.plot(r.omega, r.theta, lw=0.3, alpha=0.5)
            ax_e.plot(r.omega, r.envelope, color=line.get_color(), lw=1.2, label=label)
            ax_p.plot(r.theta, np.gradient(r.theta, r.t), lw=0.3, color=line.get_color(),
                      label=label)
        ax_e.set(title=f"{title}: E(t)", xlabel=r"$\Omega_0 + \alpha t$", ylabel=r"$\theta$, E")
        ax_p.set(title=f"{title}: phase plane", xlabel=r"$\theta$", ylabel=r"$\dot\theta$")
        ax_e.legend(fontsize=8)
    return _save(fig, path)


def plot_metric_vs_alpha(panels: Sequence[tuple[str, str, dict[str, tuple[list, list, list]]]],
                         path: Path) -> Path:
    """Figs. 13-17: per panel (title, metric name, {label: (|alpha|, numerical, formula)}).

    Numerical values as markers joined by lines, formulas (if any) dashed in the same colour.
    """
    cols = 2
    rows = math.ceil(len(panels) / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(10, 3.6 * rows), squeeze=False)
    for ax, (title, metric, series) in zip(axes.flat, panels, strict=False):
        for label, (alphas, num, formula) in series.items():
            line, = ax.plot(alphas, num, "o-", ms=4, label=label)
            if formula:
                ax.plot(alphas, formula, "--", color=line.get_color(), label=f"{label}, formula")
        ax.set(title=title, xlabel=r"$|\alpha|$", ylabel=metric)
        ax.legend(fontsize=7)
    for ax in list(axes.flat)[len(panels):]:
        ax.axis("off")
    return _save(fig, path)


def _save(fig: plt.Figure, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
