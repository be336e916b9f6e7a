"""``powertrain-sim paper``: the SDOF half of the paper as numbers, tables and figures.

Runs Table 3's cases in both directions (Cases 1-9 at |alpha| = 0.001, Cases 10-13 over
``ALPHA_GRID``), puts the numerical Emax and Omega_p beside Eqs. (46)-(48), and tests the
paper's claims of Sec. 9 against them, each with a stated tolerance. Writes into ``out``:

    table.csv, table.md   one row per run (Tables 3A-3C as numbers, with relative errors)
    claims.md             each claim of the paper, holds / does not hold, and the numbers
    summary.json          the claims and the formula error statistics
    fig08.png ... fig17.png  Figs. 8-11 (envelopes, spectrograms), 12 (harmonic balance vs
                          the slow sweep) and 13-17 (vs alpha)
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from itertools import pairwise
from pathlib import Path
from typing import Any

import numpy as np

from ... import interrupt
from ...progress import Stages
from .cases import ALPHA_GRID, CASES, case
from .grid import GridRow, run_grid
from .hbm_sweep import SweepAgreement, compare_cases
from .spectra import harmonic_ratio, window_span
from .sweep import SweepResult, run_sweep

#: A parameter "leaves a metric unchanged" when the metric's spread over its values,
#: (max - min) / mean at each alpha and direction, stays below this.
UNCHANGED = 0.05
#: A formula "matches reasonably well" when its largest relative error is below this.
REASONABLE = 0.10
#: The parts of ``reproduce`` and their rough shares of its run time (measured on 2 cores:
#: grid 73 s, spectra 4 s, figures 24 s, harmonic balance 430 s), for one progress bar.
STAGES = (("sweeps", 15.0), ("spectra", 1.0), ("figures", 5.0), ("harmonic balance", 79.0))


@dataclass(frozen=True)
class Claim:
    text: str  # the paper's claim
    holds: bool
    evidence: str

    def to_json(self) -> dict[str, Any]:
        return {"claim": self.text, "holds": self.holds, "evidence": self.evidence}


def _select(rows: Sequence[GridRow], n: int, **match: Any) -> list[GridRow]:
    return [r for r in rows if r.case == n and all(getattr(r, k) == v for k, v in match.items())]


def _spread(rows: Sequence[GridRow], metric: str) -> float:
    """Largest relative spread of a metric across the members at one (direction, alpha)."""
    worst = 0.0
    for key in {(r.direction, r.alpha) for r in rows}:
        v = np.array([getattr(r, metric) for r in rows if (r.direction, r.alpha) == key])
        worst = max(worst, float((v.max() - v.min()) / v.mean()))
    return worst


def _max_abs(values: Sequence[float]) -> float:
    return float(np.max(np.abs(values)))


def evaluate_claims(rows: Sequence[GridRow]) -> list[Claim]:
    """The claims of Sec. 7 and 9 against the sweeps (tolerances UNCHANGED, REASONABLE)."""
    c10, c11 = _select(rows, 10), _select(rows, 11)
    c12_13 = _select(rows, 12, direction="up") + _select(rows, 13, direction="down")  # as the paper
    claims = []
    falls = []
    for key in sorted({(r.direction, r.alpha) for r in c10}):
        e = [r.Emax for r in sorted(c10, key=lambda r: r.Th) if (r.direction, r.alpha) == key]
        falls.append(all(b < a for a, b in pairwise(e)))
    drop = [1 - r1.Emax / r0.Emax for r0 in c10 if r0.Th == 0
            for r1 in c10 if r1.Th == 0.1 and (r1.direction, r1.alpha) == (r0.direction, r0.alpha)]
    claims.append(Claim("More hysteresis Th lowers Emax, for |alpha| up to 0.03, both directions "
                        "(Case 10, Fig. 13a-b)", all(falls),
                        f"Emax falls with Th at {sum(falls)} of {len(falls)} (direction, alpha); "
                        f"Th 0 -> 0.1 lowers it by {min(drop):.1%} to {max(drop):.1%}"))
    for text, rs, metric in (
        ("Hysteresis does not change Omega_p significantly (Case 10, Fig. 13c-d)", c10, "Omega_p"),
        ("Preload Tp changes neither Emax (Case 11, Fig. 14) ...", c11, "Emax"),
        ("... nor Omega_p (Case 11, Fig. 14)", c11, "Omega_p"),
        ("The stiffness ratio eta does not affect Emax (Cases 12-13, Fig. 15a-b)", c12_13, "Emax"),
    ):
        s = _spread(rs, metric)
        claims.append(Claim(text, s < UNCHANGED, f"largest spread of {metric} across the members "
                            f"at one (direction, alpha): {s:.1%} (tolerance {UNCHANGED:.0%})"))
    s_eta, s_th = _spread(c12_13, "Omega_p"), _spread(c10, "Omega_p")
    claims.append(Claim("eta has a dominant effect on Omega_p (Cases 12-13, Fig. 15c-d)",
                        s_eta > 2 * max(s_th, _spread(c11, "Omega_p")),
                        f"spread of Omega_p across eta {s_eta:.1%}, across Th {s_th:.1%}"))
    f16 = [r for r in c10 if r.Th > 0]
    e46 = _max_abs([r.Emax_error for r in f16])
    claims.append(Claim("Eq. (46) approximates Emax reasonably well for |alpha| <= 0.03, both "
                        "directions (Case 10, Th = 0.05, 0.1, Fig. 16)", e46 < REASONABLE,
                        f"largest |error| {e46:.1%}; errors from {min(r.Emax_error for r in f16):+.1%}"
                        f" to {max(r.Emax_error for r in f16):+.1%} (tolerance {REASONABLE:.0%})"))
    f17 = [r for r in c12_13 if r.eta < 1]
    for grouping, attr in (("outside", "Omega_p_error"), ("inside", "Omega_p_error_inside")):
        err = [getattr(r, attr) for r in f17]
        claims.append(Claim(f"Eqs. (47)-(48) ({grouping} grouping) match Omega_p closely "
                            "(Cases 12 up, 13 down, eta = 0.1, 0.3, 0.5, Fig. 17)",
                            _max_abs(err) < REASONABLE,
                            f"largest |error| {_max_abs(err):.1%}, median |error| "
                            f"{float(np.median(np.abs(err))):.1%} over {len(err)} runs"))
    return claims


def grouping_evidence(rows: Sequence[GridRow]) -> dict[str, Any]:
    """Mean and median |error| of both groupings of Eqs. (47)-(48), per direction, eta < 1."""
    out: dict[str, Any] = {}
    for direction in ("up", "down"):
        rs = [r for r in rows if r.case in (12, 13) and r.eta < 1 and r.direction == direction]
        for grouping, attr in (("outside", "Omega_p_error"), ("inside", "Omega_p_error_inside")):
            err = np.abs([getattr(r, attr) for r in rs])
            out[f"{direction}_{grouping}"] = {"mean_abs_error": float(err.mean()),
                                              "median_abs_error": float(np.median(err)),
                                              "runs": len(rs)}
    return out


def write_tables(rows: Sequence[GridRow], out: Path) -> None:
    data = [r.to_json() for r in rows]
    with (out / "table.csv").open("w", newline="", encoding="utf-8") as fh:
        w = csv.DictWriter(fh, fieldnames=list(data[0]))
        w.writeheader()
        w.writerows(data)
    head = ("| case | dir | eta | Tp | Th | zeta | alpha | Emax | Eq. 46 | err | Omega_p | "
            "Eq. 47/48 | err | inside | err |")
    lines = [head, "|" + "---|" * (head.count("|") - 1)]
    for r in rows:
        lines.append(f"| {r.case} | {r.direction} | {r.eta:g} | {r.Tp:g} | {r.Th:g} | {r.zeta:g} "
                     f"| {r.alpha:+g} | {r.Emax:.4f} | {r.Emax_formula:.4f} | {r.Emax_error:+.1%} "
                     f"| {r.Omega_p:.4f} | {r.Omega_p_formula:.4f} | {r.Omega_p_error:+.1%} "
                     f"| {r.Omega_p_formula_inside:.4f} | {r.Omega_p_error_inside:+.1%} |")
    (out / "table.md").write_text("\n".join(lines) + "\n", encoding="utf-8")


def _series(rows: Sequence[GridRow], n: int, direction: str, member: str, metric: str,
            formula: str | None) -> dict[str, tuple[list, list, list]]:
    series: dict[str, tuple[list, list, list]] = {}
    for value in sorted({getattr(r, member) for r in _select(rows, n, direction=direction)}):
        rs = sorted(_select(rows, n, direction=direction, **{member: value}),
                    key=lambda r: abs(r.alpha))
        series[f"{member} = {value:g}"] = ([abs(r.alpha) for r in rs], [getattr(r, metric) for r in rs],
                                           [getattr(r, formula) for r in rs] if formula else [])
    return series


Labelled = list[tuple[str, SweepResult]]


def spectrum_runs() -> dict[str, Labelled]:
    """The runs of Figs. 8-11, (label, result) for up and down: Cases 1-5 at |alpha| = 0.001,
    Case 1 also at |alpha| = 0.005 and at zeta = 0.075."""

    def runs(n: int, **change: float) -> Labelled:
        res = []
        for c in case(n, "both"):
            p = replace(c.params, **{k: v for k, v in change.items() if k != "alpha"})
            a = math.copysign(change.get("alpha", abs(c.alpha)), c.alpha)
            label = ", ".join(f"{k} {v:g}" for k, v in change.items())
            res.append((f"Case {n} {c.direction}" + (f" ({label})" if label else ""),
                        run_sweep(p, a)))
        return res

    return {"1": runs(1), "2": runs(2), "1 fast": runs(1, alpha=0.005),
            "1 damped": runs(1, zeta=0.075), "3": runs(3), "4": runs(4), "5": runs(5)}


def spectral_claims(runs: dict[str, Labelled]) -> list[Claim]:
    """Sec. 7's claims on harmonics, measured by ``spectra.harmonic_ratio`` (orders 1/3, 1/2,
    2, 3, 4 against 1) with one window length for every run compared."""
    span = window_span(0.005)

    def ratio(key: str) -> list[float]:
        return [harmonic_ratio(r, span) for _, r in runs[key]]

    lin, slow, fast = ratio("2"), ratio("1"), ratio("1 fast")
    stiff, pre, hyst = ratio("3"), ratio("4"), ratio("5")

    def show(name: str, v: list[float]) -> str:
        return f"{name} {v[0]:.4f} up / {v[1]:.4f} down"

    return [
        Claim("The linear system responds at the primary order only (Case 2, Fig. 9b, d)",
              max(lin) < 0.01, show("harmonic ratio", lin) + " (tolerance 0.01)"),
        Claim("A faster sweep suppresses the super- and sub-harmonics (Case 1, |alpha| 0.001 -> "
              "0.005, Figs. 9-10)", all(f < s for f, s in zip(fast, slow, strict=True)),
              show("harmonic ratio at 0.001:", slow) + "; " + show("at 0.005:", fast)),
        Claim("The piecewise stiffness makes most of the harmonics; preload and hysteresis only "
              "minor super-harmonics (Cases 3-5, Fig. 11)",
              min(stiff) > 10 * max(pre + hyst),
              "; ".join(show(f"Case {n}", v) for n, v in (("3", stiff), ("4", pre), ("5", hyst)))),
    ]


def _figures(rows: Sequence[GridRow], runs: dict[str, Labelled], out: Path,
             progress: Callable[[float, float], None] | None = None) -> list[Path]:
    from . import sweep_plots as sp

    c1, c2 = runs["1"], runs["2"]
    total = 9
    paths = [sp.plot_envelopes([("run-up", [c1[0], c2[0]]), ("run-down", [c1[1], c2[1]])],
                               out / "fig08.png")]
    for shown, name in (([c1[0], c2[0], c1[1], c2[1]], "fig09.png"),
                        (runs["1 fast"] + runs["1 damped"], "fig10.png"),
                        (runs["3"] + runs["4"] + runs["5"], "fig11.png")):
        if progress is not None:
            progress(len(paths), total)
        paths.append(sp.plot_spectrograms(shown, out / name))
    # figure: (cases, varied member, metrics, formula column or None)
    figs = {13: ((10,), "Th", ("Emax", "Omega_p"), None),
            14: ((11,), "Tp", ("Emax", "Omega_p"), None),
            15: ((12, 13), "eta", ("Emax", "Omega_p"), None),
            16: ((10,), "Th", ("Emax",), "Emax_formula"),
            17: ((12, 13), "eta", ("Omega_p",), "Omega_p_formula")}
    for fig, (ns, member, metrics, formula) in figs.items():
        panels = []
        for direction in ("up", "down"):
            for n in ns:
                for metric in metrics:
                    panels.append((f"Case {n}, run-{direction}: {metric}", metric,
                                   _series(rows, n, direction, member, metric, formula)))
        if progress is not None:
            progress(len(paths), total)
        paths.append(sp.plot_metric_vs_alpha(panels, out / f"fig{fig}.png"))
    return paths


def hbm_claim(runs: Sequence[SweepAgreement]) -> Claim:
    """Fig. 12: the harmonic balance against the slow sweep, peak against peak (like for like:
    the HBM's Hilbert envelope about theta_m), within REASONABLE."""
    err = {f"Case {r.case} {r.direction}": r.Emax_hbm_hilbert / r.Emax_sweep - 1 for r in runs}
    return Claim("The harmonic balance agrees with the numerical slow sweep (|alpha| = 0.001), "
                 "Cases 6-9 (Fig. 12)", _max_abs(list(err.values())) < REASONABLE,
                 "HBM peak vs sweep peak: " + ", ".join(f"{k} {v:+.1%}" for k, v in err.items())
                 + " (the sweep lags the quasi-static branch: the gap closes as |alpha| -> 0, "
                 "tests/test_hbm.py)")


def reproduce(out: Path, progress: Stages | None = None) -> dict[str, Any]:
    """Run everything, write the files (see module doc); returns the summary.

    ``progress``: one bar over ``STAGES``. The pools stop on a signal at their next poll;
    the serial parts (spectra, figures) run under ``interrupt.immediate``, so that Ctrl-C
    ends them at once too (the caller's ``fsutil.replacing`` restores the folder)."""
    bar = progress or Stages(STAGES, enabled=False)
    out.mkdir(parents=True, exist_ok=True)
    jobs = [(n, c) for n in CASES for c in case(n, "both")]
    rows = run_grid(jobs, bar.part("sweeps"))
    bar.advance()
    write_tables(rows, out)
    with interrupt.immediate():
        runs = spectrum_runs()
        bar.advance()
        claims = spectral_claims(runs) + evaluate_claims(rows)
        figures = _figures(rows, runs, out, bar.part("figures"))
        bar.advance()
    from .hbm_plots import fig12

    hbm_runs = compare_cases(progress=bar.part("harmonic balance"))
    with interrupt.immediate():
        figures.append(fig12(out, hbm_runs))
    bar.advance()
    claims.append(hbm_claim(hbm_runs))
    lines = ["# The paper's SDOF claims against our sweeps", "",
             f"'Unchanged': spread below {UNCHANGED:.0%}; 'reasonably well': |error| below "
             f"{REASONABLE:.0%}. Sweeps 0.25 <-> 1.8, |alpha| in {list(ALPHA_GRID)}.", ""]
    lines += [f"- **{'holds' if c.holds else 'does NOT hold'}**: {c.text}. {c.evidence}."
              for c in claims]
    (out / "claims.md").write_text("\n".join(lines) + "\n", encoding="utf-8")
    summary = {"runs": len(rows), "claims": [c.to_json() for c in claims],
               "grouping_47_48": grouping_evidence(rows),
               "files": sorted(p.name for p in [*figures, out / "table.csv", out / "table.md",
                                                out / "claims.md"])}
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
    return summary
