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
from ..signals.spectra import OrderTrack, Spectrogram

SIZE, DPI = (10.0, 5.625), 160
DEG = 180.0 / np.pi
ORDER_COLOURS = {2.0: "tab:blue", 4.0: "tab:orange", 6.0: "tab:green"}
DB_RANGE = 60.0  # colour scale: the top 60 dB of each spectrogram


def png(fig: Figure) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=DPI)
    plt.close(fig)
    return buf.getvalue()


def time_plots(frames: np.ndarray, p: DrivelineParams, window: tuple[float, float],
               t_max: float) -> bytes:
    """Fig. 4 style: flywheel speed, theta01 with the stage boundaries, both mesh
    deflections with the backlash band."""
    t = frames[:, F.T]
    fig, ax = plt.subplots(4, 1, figsize=(SIZE[0], SIZE[1] * 1.5), sharex=True,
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
    for a, col, name in ((ax[2], F.DELTA23, "delta23"), (ax[3], F.DELTA34, "delta34")):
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
                     orders: Sequence[float] = (2.0, 4.0, 6.0)) -> bytes:
    """Figs. 3, 5, 7 style: STFT magnitude in dB; engine orders from the window-mean speed of
    each slice (``speed_rpm`` at ``spec.t``), natural frequencies as horizontal lines."""
    db = spec.db()
    top = float(db.max())
    fig, ax = plt.subplots(figsize=SIZE, layout="constrained")
    dt = spec.hop / spec.fs
    im = ax.imshow(db, origin="lower", aspect="auto", cmap="magma", vmin=top - DB_RANGE, vmax=top,
                   extent=(spec.t[0] - dt / 2, spec.t[-1] + dt / 2, spec.f[0], spec.f[-1]),
                   interpolation="nearest")
    fig.colorbar(im, ax=ax, label=f"amplitude (dB re 1 {spec.unit})")
    last = max(0, int(np.searchsorted(spec.t, window[1], side="right")) - 1)
    for k in orders:
        f = k * speed_rpm / 60.0
        ax.plot(spec.t, f, color="w", lw=1.0, ls="--", alpha=0.85)
        if f[last] < spec.f[-1]:
            ax.annotate(f"order {k:g}", (spec.t[last], f[last]), color="w", fontsize=9,
                        ha="right", va="bottom")
    for stage, style, x in zip(natural_hz, ("-", ":"), (0.01, 0.2), strict=False):
        for fn in natural_hz[stage]:
            if fn < spec.f[-1]:
                ax.axhline(fn, color="c", lw=1.0, ls=style, alpha=0.9)
                ax.annotate(f"{fn:.0f} Hz ({stage})", (x, fn), xycoords=("axes fraction", "data"),
                            color="c", fontsize=8, ha="left", va="bottom")
    ax.set_xlim(*window)
    ax.set_ylim(0, spec.f[-1])
    ax.set_xlabel("time (s)")
    ax.set_ylabel("frequency (Hz)")
    d = spec.describe()
    ax.set_title(f"{title}\nSTFT: Hann {d['window_s'] * 1e3:.0f} ms, {d['overlap'] * 100:.1f} % "
                 f"overlap, FFT {d['nfft']}; dashed: engine orders; cyan: natural frequencies "
                 "(solid stage I, dotted stage II_d)", fontsize=10)
    return png(fig)


def order_plot(tracks: Sequence[OrderTrack], natural_hz: Mapping[str, Sequence[float]]) -> bytes:
    """Order tracks of dtheta01 against engine speed; dotted: speeds where an order meets a
    clutch mode (rpm = 60 f / k)."""
    fig, ax = plt.subplots(figsize=SIZE, layout="constrained")
    for tr in tracks:
        col = ORDER_COLOURS.get(tr.order)
        ax.plot(tr.speed_rpm, tr.amplitude / RPM, ".-", ms=3, lw=0.8, color=col,
                label=f"order {tr.order:g}")
        for f in (natural_hz["I"][0], natural_hz["II_d"][0]):
            ax.axvline(60.0 * f / tr.order, color=col, ls=":", lw=0.8)
    ax.set_xlabel("engine (flywheel) speed (rpm)")
    ax.set_ylabel("dtheta01 amplitude (rpm)")
    ax.set_title("Order tracks of dtheta01 (STFT slices); dotted: order k meets the clutch mode, "
                 f"{natural_hz['I'][0]:.0f} Hz (stage I) and {natural_hz['II_d'][0]:.0f} Hz "
                 "(stage II_d)", fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend()
    return png(fig)


def envelope_plot(env: Envelope, dtheta01: np.ndarray) -> bytes:
    fig, ax = plt.subplots(figsize=SIZE, layout="constrained")
    ax.plot(env.t, dtheta01 / RPM, lw=0.7, color="0.3", label="dtheta01")
    ax.plot(env.t, env.envelope / RPM, lw=1.2, color="tab:red", label="Hilbert envelope")
    ax.plot([env.t_peak], [env.peak / RPM], "o", color="tab:red")
    ax.annotate(f"max {env.peak / RPM:.1f} rpm at {env.t_peak:.3f} s", (env.t_peak, env.peak / RPM),
                xytext=(8, 0), textcoords="offset points", va="center", color="tab:red")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("dtheta01 (rpm)")
    ax.set_title("Clutch relative speed and its envelope |x + i H[x]|")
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
