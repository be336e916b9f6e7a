"""The band plot and report page of ``uncertainty --out``: bands.png, bands.json, report.html."""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from .. import __version__
from ..report.html import esc, image, page, table
from ..report.plots import SIZE, png
from .montecarlo import Bands


def band_plot(res: Bands) -> bytes:
    """The dtheta01 envelope's 5-95 % band and median against time; the metrics' bands."""
    env = res.envelope_band()
    fig, ax = plt.subplots(1, 2, figsize=SIZE, layout="constrained",
                           gridspec_kw={"width_ratios": [2.2, 1]})
    ax[0].fill_between(res.grid, env[0], env[2], color="tab:blue", alpha=0.3, label="5-95 %")
    ax[0].plot(res.grid, env[1], color="tab:blue", label="median")
    ax[0].set(xlabel="t (s)", ylabel="|dtheta01| envelope (rpm)",
              title=f"dtheta01 envelope band, {res.samples} samples")
    ax[0].legend()
    keys = list(res.metrics)
    for i, k in enumerate(keys):
        b = res.band(res.metrics[k])
        scale = b["p50"] or 1.0  # signed: every median at 1
        lo, hi = sorted((b["p05"] / scale, b["p95"] / scale))
        mid = b["p50"] / scale
        ax[1].errorbar([mid], [i], xerr=[[mid - lo], [hi - mid]], fmt="o", color="tab:blue",
                       capsize=3)
    ax[1].set_yticks(range(len(keys)), keys, fontsize=7)
    ax[1].axvline(1.0, color="0.7", lw=0.8)
    ax[1].set(xlabel="relative to the median", title="5 / 50 / 95 %")
    return png(fig)


def write_bands(res: Bands, out: str | Path) -> list[Path]:
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    fig = band_plot(res)
    j = res.to_json()
    rows = [[k, b["p05"], b["p50"], b["p95"]] for k, b in j["bands"].items()]
    varied = ", ".join(f"{k} ({v:g})" for k, v in res.sigma.items()) or "nothing"
    body = (image(fig, "bands") + f"<p>{res.samples} samples, seed {res.seed}; relative "
            f"one-sigma: {esc(varied)}; window {res.window[0]:g}-{res.window[1]:g} s; envelope "
            f"hold {res.hold_s:.3g} s.</p>" + table(["quantity", "5 %", "50 %", "95 %"], rows))
    (out / "bands.png").write_bytes(fig)
    (out / "bands.json").write_text(json.dumps(j, indent=2, allow_nan=False), encoding="utf-8")
    (out / "report.html").write_text(page("Uncertainty bands", [("Monte Carlo", body)],
                                          __version__), encoding="utf-8")
    return [out / n for n in ("report.html", "bands.png", "bands.json")]
