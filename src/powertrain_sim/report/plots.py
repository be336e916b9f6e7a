"""The report's figures (matplotlib, headless Agg), 16:9 at 1600 x 900 px for slides.

Every function takes result records and returns PNG bytes; nothing here computes physics.
"""

from __future__ import annotations

import io
from collections.abc import Mapping, Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure

from ..models import frame as F
from ..params import DrivelineParams
from ..signals.envelope import Envelope
from ..signals.inputs import RPM
from ..signals.runup import Campbell, Crossing, Segment
from ..signals.spectra import OrderTrack, Spectrogram

SIZE, DPI = (10.0, 5.625), 160
DEG = 180.0 / np.pi
ORDER_COLOURS = {2.0: "tab:blue", 4.0: "tab:orange", 6.0: "tab:green"}
DB_RANGE = 60.0  # colour scale without limits given: the top 60 dB of the spectrogram
SEGMENT_STYLE = {"up": "-", "down": "--"}


def png(fig: Figure) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=DPI)
    plt.close(fig)
    return buf.getvalue()


def time_plots(frames: np.ndarray, p: DrivelineParams, window: tuple[float, float],
               t_max: float, envelope: Envelope | None = None) -> bytes:
    """Fig. 4 style: flywheel speed, theta01 with the stage boundaries, dtheta01 in rpm (the
    Table 2 quantity, with its envelope), both mesh deflections with the backlash band."""
    t = frames[:, F.T]
    fig, ax = plt.subplots(5, 1, figsize=(SIZE[0], SIZE[1] * 1.8), sharex=True,
                           layout="constrained")
    ax[0].plot(t, frames[:, F.OMEGA0] / RPM, lw=0.8, color="k")
    ax[0].set_ylabel("flywheel speed\n(rpm)")
    ax[1].plot(t, frames[:, F.THETA01] * DEG, lw=0.8, color="tab:red")
    for y, style, name in ((p.phi_I_d, "--", "stage I/II"), (-p.phi_I_c, "--", None),
                           (p.phi_I_d + p.phi_II_d, ":", "stage II/III"),
                           (-p.phi_I_c - p.phi_II_c, ":", None)):
        ax[1].axhline(y * DEG, ls=style, color="0.4", lw=1, label=name)
    lim = max(np.abs(frames[:, F.THETA01]).max(), p.phi_I_d, p.phi_I_c) * DEG * 1.15
    ax[1].set_ylim(-lim, lim)
    ax[1].set_ylabel("theta01 (deg)")
    ax[1].legend(loc="upper right", fontsize=8)
    ax[2].plot(t, F.dtheta01(frames) / RPM, lw=0.7, color="tab:purple", label="dtheta01")
    if envelope is not None:
        ax[2].plot(envelope.t, envelope.envelope / RPM, lw=1.0, color="0.35",
                   label=f"{envelope.method} envelope")
        ax[2].legend(loc="upper right", fontsize=8)
    ax[2].set_ylabel("dtheta01 (rpm)")
    for a, col, name in ((ax[3], F.DELTA23, "delta23"), (ax[4], F.DELTA34, "delta34")):
        a.axhspan(-p.b / 2 * 1e3, p.b / 2 * 1e3, color="tab:blue", alpha=0.12,
                  label=f"backlash +-b/2 = {p.b / 2 * 1e3:g} mm")
        a.plot(t, frames[:, col] * 1e3, lw=0.6, color="tab:blue")
        a.set_ylabel(f"{name} (mm)")
        a.legend(loc="upper right", fontsize=8)
    for a in ax:
        a.axvline(t_max, color="tab:purple", lw=0.8, alpha=0.7)
        a.grid(alpha=0.3)
    ax[0].annotate("t_max", (t_max, 1.0), xycoords=("data", "axes fraction"), color="tab:purple",
                   ha="left", va="top", fontsize=8)
    ax[-1].set_xlim(*window)
    ax[-1].set_xlabel("time (s)")
    fig.suptitle("Time histories over the analysis window (Fig. 4 style)")
    return png(fig)


def spectrogram_plot(spec: Spectrogram, title: str, speed_rpm: np.ndarray,
                     natural_hz: Mapping[str, Sequence[float]], window: tuple[float, float],
                     orders: Sequence[float] = (2.0, 4.0, 6.0),
                     clim: tuple[float, float] | None = None,
                     bands: Sequence[tuple[str, float]] | None = None) -> bytes:
    """Figs. 3, 5, 7 style: STFT magnitude in dB; engine orders from the window-mean speed of
    each slice (``speed_rpm`` at ``spec.t``), natural frequencies as horizontal lines. One
    panel per band (name, upper Hz; default the whole band), all on the colour scale
    ``clim`` (default: the top DB_RANGE dB)."""
    db = spec.db()
    bands = bands or [(f"0-{spec.f[-1]:g} Hz", float(spec.f[-1]))]
    if clim is None:
        clim = (float(db.max()) - DB_RANGE, float(db.max()))
    fig, axes = plt.subplots(1, len(bands), figsize=SIZE, layout="constrained", squeeze=False)
    dt = spec.hop / spec.fs
    last = max(0, int(np.searchsorted(spec.t, window[1], side="right")) - 1)
    for ax, (name, top) in zip(axes[0], bands, strict=True):
        im = ax.imshow(db, origin="lower", aspect="auto", cmap="magma", vmin=clim[0],
                       vmax=clim[1], extent=(spec.t[0] - dt / 2, spec.t[-1] + dt / 2, spec.f[0],
                                             spec.f[-1]), interpolation="nearest")
        for k in orders:
            f = k * speed_rpm / 60.0
            ax.plot(spec.t, f, color="w", lw=1.0, ls="--", alpha=0.85)
            if f[last] < top:
                ax.annotate(f"order {k:g}", (spec.t[last], f[last]), color="w", fontsize=9,
                            ha="right", va="bottom")
        for stage, style, x in zip(natural_hz, ("-", ":"), (0.01, 0.35), strict=False):
            for fn in natural_hz[stage]:
                if fn < top:
                    ax.axhline(fn, color="c", lw=1.0, ls=style, alpha=0.9)
                    ax.annotate(f"{fn:.0f} Hz ({stage})", (x, fn),
                                xycoords=("axes fraction", "data"), color="c", fontsize=8,
                                ha="left", va="bottom")
        ax.set_xlim(*window)
        ax.set_ylim(0, top)
        ax.set_xlabel("time (s)")
        ax.set_ylabel("frequency (Hz)")
        ax.set_title(name, fontsize=10)
    fig.colorbar(im, ax=axes[0].tolist(), label=f"amplitude (dB re 1 {spec.unit})")
    d = spec.describe()
    fig.suptitle(f"{title}\nSTFT: Hann {d['window_s'] * 1e3:.0f} ms, {d['overlap'] * 100:.1f} % "
                 f"overlap, FFT {d['nfft']}; colour {clim[0]:.0f} to {clim[1]:.0f} dB; dashed: "
                 "engine orders; cyan: natural frequencies (solid stage I, dotted stage II_d)",
                 fontsize=10)
    return png(fig)


def campbell_plot(cbs: Sequence[Campbell], natural_hz: Mapping[str, Sequence[float]],
                  orders: Sequence[float], clim: tuple[float, float], fmax: float) -> bytes:
    """Campbell diagrams (one panel per direction): amplitude over engine speed and
    frequency, engine orders as lines f = k n / 60, the clutch modes as horizontal lines."""
    fig, axes = plt.subplots(1, len(cbs), figsize=SIZE, layout="constrained", squeeze=False)
    for ax, cb in zip(axes[0], cbs, strict=True):
        e = cb.edges_rpm()
        df = cb.f[1] - cb.f[0]
        im = ax.pcolormesh(e, np.append(cb.f - df / 2, cb.f[-1] + df / 2), cb.db(), cmap="magma",
                           vmin=clim[0], vmax=clim[1], shading="flat", rasterized=True)
        n = np.array([e[0], e[-1]])
        for k in orders:
            ax.plot(n, k * n / 60.0, color=ORDER_COLOURS.get(k, "w"), lw=1.2, ls="--")
            ax.annotate(f"{k:g}", (n[1], min(k * n[1] / 60.0, fmax)), color="w", fontsize=9,
                        ha="right", va="top")
        for stage, style in zip(natural_hz, ("-", ":"), strict=False):
            for f in natural_hz[stage]:
                if f < fmax:
                    ax.axhline(f, color="c", lw=1.0, ls=style)
                    ax.annotate(f"{f:.0f} Hz ({stage})", (0.01, f),
                                xycoords=("axes fraction", "data"), color="c", fontsize=8,
                                va="bottom")
        ax.set_xlim(*n)
        ax.set_ylim(0, fmax)
        ax.set_xlabel("engine speed (rpm)")
        ax.set_ylabel("frequency (Hz)")
        ax.set_title(f"run-{cb.direction}", fontsize=10)
    fig.colorbar(im, ax=axes[0].tolist(), label=f"dtheta01 amplitude (dB re 1 {cbs[0].unit})")
    fig.suptitle("Campbell diagram of dtheta01: one STFT slice per column; dashed: "
                 "engine orders; cyan: clutch modes (solid stage I, dotted stage II_d)",
                 fontsize=10)
    return png(fig)


def order_plot(tracks: Sequence[OrderTrack], natural_hz: Mapping[str, Sequence[float]],
               segs: Sequence[Segment] = (), marks: Sequence[Crossing] = ()) -> bytes:
    """Order tracks of dtheta01 against engine speed, one line per monotonic segment (solid
    run-up, dashed run-down); mode crossings (order k meets a clutch mode at 60 f / k rpm)
    marked and labelled on the track."""
    fig, ax = plt.subplots(figsize=SIZE, layout="constrained")
    for tr in tracks:
        col = ORDER_COLOURS.get(tr.order)
        for n, seg in enumerate(segs):
            ax.plot(tr.speed_rpm[seg.index], tr.amplitude[seg.index] / RPM, SEGMENT_STYLE[seg.direction],
                    marker=".", ms=3, lw=0.9, color=col,
                    label=f"order {tr.order:g}" if n == 0 else None)
        for c in marks:
            if c.order != tr.order:
                continue
            y = _on_track(tr, segs, c)
            if np.isfinite(y):
                ax.plot([c.rpm], [y / RPM], "o", mfc="none", color=col, ms=7)
                ax.annotate(c.label, (c.rpm, y / RPM), xytext=(4, 6), textcoords="offset points",
                            fontsize=7, color=col, rotation=30)
            else:  # the track is empty there (below two resolution bins): a line only
                ax.axvline(c.rpm, color=col, ls=":", lw=0.8)
                ax.annotate(c.label, (c.rpm, 0.02), xycoords=("data", "axes fraction"),
                            fontsize=7, color=col, rotation=90, ha="right", va="bottom")
    ax.set_xlabel("engine (flywheel) speed (rpm)")
    ax.set_ylabel("dtheta01 amplitude (rpm)")
    ax.set_title("Order tracks of dtheta01 per monotonic segment (solid run-up, dashed run-down); "
                 f"circles: order k meets a clutch mode ({natural_hz['I'][0]:.0f} Hz stage I, "
                 f"{natural_hz['II_d'][0]:.0f} Hz stage II_d, ...)", fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend()
    return png(fig)


def _on_track(tr: OrderTrack, segs: Sequence[Segment], c: Crossing) -> float:
    """The track's amplitude at the crossing's speed in a segment of its direction."""
    for seg in segs:
        v = tr.speed_rpm[seg.index]
        if seg.direction == c.direction and v.min() <= c.rpm <= v.max():
            a = tr.amplitude[seg.index]
            order = np.argsort(v)
            return float(np.interp(c.rpm, v[order], a[order]))
    return float("nan")


def envelope_plot(env: Envelope, dtheta01: np.ndarray, hilbert: Envelope | None = None) -> bytes:
    fig, ax = plt.subplots(figsize=SIZE, layout="constrained")
    ax.plot(env.t, dtheta01 / RPM, lw=0.7, color="0.3", label="dtheta01")
    ax.plot(env.t, env.envelope / RPM, lw=1.2, color="tab:red",
            label=f"peak-hold envelope ({env.hold_s * 1e3:.0f} ms)")
    if hilbert is not None:
        ax.plot(hilbert.t, hilbert.envelope / RPM, lw=0.8, ls=":", color="tab:blue",
                label=f"Hilbert envelope (reference; max {hilbert.peak / RPM:.0f} rpm)")
    ax.plot([env.t_peak], [env.peak / RPM], "o", color="tab:red")
    ax.annotate(f"max {env.peak / RPM:.1f} rpm at {env.t_peak:.3f} s", (env.t_peak, env.peak / RPM),
                xytext=(8, 0), textcoords="offset points", va="center", color="tab:red")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("dtheta01 (rpm)")
    ax.set_title("Clutch relative speed and its envelope (largest |dtheta01| within the hold "
                 "window)")
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right")
    return png(fig)


def overlay_plot(series: dict[str, np.ndarray], t: np.ndarray, ylabel: str, title: str) -> bytes:
    """Several models' traces of one quantity on one axis (compare)."""
    fig, ax = plt.subplots(figsize=SIZE, layout="constrained")
    for (name, y), lw in zip(series.items(), (1.0, 0.8, 0.8), strict=False):
        ax.plot(t, y, lw=lw, label=name)
    ax.set_xlabel("time (s)")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend()
    return png(fig)


def sweep_plot(param: str, factors: np.ndarray, pp_rpm: np.ndarray, rattle_23: np.ndarray,
               corr: float) -> bytes:
    """Fig. 6: dtheta01_pp and rattle_23 against the parameter factor, two axes."""
    fig, ax = plt.subplots(figsize=SIZE, layout="constrained")
    ax.plot(factors, pp_rpm, "o-", color="tab:red", label="dtheta01_pp")
    ax.set_xlabel(f"factor on {param} (1 = base set)")
    ax.set_ylabel("dtheta01_pp (rpm)", color="tab:red")
    ax2 = ax.twinx()
    ax2.plot(factors, rattle_23, "s--", color="tab:blue", label="rattle_23")
    ax2.set_ylabel("rattle_23 (%)", color="tab:blue")
    ax.set_title(f"Start-up metrics against {param} (Fig. 6 style); Pearson r = {corr:.3f}")
    ax.grid(alpha=0.3)
    fig.legend(loc="upper left", bbox_to_anchor=(0.08, 0.92))
    return png(fig)
