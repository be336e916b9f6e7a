"""The report's interactive figures (plotly): zoom, pan, hover read-out, linked time axes.

Each function takes result records and returns a plotly Figure; ``Embedder`` turns them
into HTML fragments, with plotly.js inlined once per page (the first figure), so that
report.html stays one file that opens offline. Nothing here computes physics.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
import plotly.graph_objects as go
import plotly.io as pio
from plotly.subplots import make_subplots

from ..models import frame as F
from ..params import DrivelineParams
from ..signals.envelope import Envelope
from ..signals.inputs import RPM
from ..signals.runup import Campbell, Crossing, Segment
from ..signals.spectra import OrderTrack, Spectrogram

DEG = 180.0 / np.pi
ORDER_COLOURS = {2.0: "#1f77b4", 4.0: "#ff7f0e", 6.0: "#2ca02c"}
MODE_COLOUR = "#17becf"
CONFIG = {"displaylogo": False, "responsive": True, "scrollZoom": True}


class Embedder:
    """Figures to HTML fragments; the first carries plotly.js (inline, ~4.5 MB), or, with
    ``plotlyjs`` a path ending in .js, a script tag loading it from there (many pages that
    share one copy: the fleet's per-bag reports)."""

    def __init__(self, plotlyjs: bool | str = True) -> None:
        self.count = 0
        self.plotlyjs = plotlyjs

    def __call__(self, fig: go.Figure) -> str:
        self.count += 1
        return pio.to_html(fig, full_html=False,
                           include_plotlyjs=self.plotlyjs if self.count == 1 else False,
                           config=CONFIG, default_width="100%")


def _layout(fig: go.Figure, title: str, height: int) -> go.Figure:
    fig.update_layout(title={"text": title, "font": {"size": 14}}, height=height,
                      template="plotly_white", margin={"l": 70, "r": 30, "t": 60, "b": 90},
                      hovermode="x unified",
                      legend={"orientation": "h", "yref": "container", "y": 0.0,
                              "yanchor": "bottom"})
    return fig


def time_figure(frames: np.ndarray, p: DrivelineParams, t_max: float,
                envelope: Envelope | None) -> go.Figure:
    """Speed, theta01, dtheta01 (rpm) with its envelope, delta23, delta34 on one linked time
    axis (shared x: zoom one, all follow)."""
    t = frames[:, F.T]
    rows = ("flywheel speed (rpm)", "theta01 (deg)", "dtheta01 (rpm)", "delta23 (mm)",
            "delta34 (mm)")
    fig = make_subplots(rows=len(rows), cols=1, shared_xaxes=True, vertical_spacing=0.025)
    line = {"width": 1}
    fig.add_scatter(x=t, y=frames[:, F.OMEGA0] / RPM, name="flywheel speed", line={**line,
                    "color": "black"}, row=1, col=1)
    fig.add_scatter(x=t, y=frames[:, F.THETA01] * DEG, name="theta01", line={**line,
                    "color": "#d62728"}, row=2, col=1)
    for y, dash in ((p.phi_I_d, "dash"), (-p.phi_I_c, "dash"), (p.phi_I_d + p.phi_II_d, "dot"),
                    (-p.phi_I_c - p.phi_II_c, "dot")):
        fig.add_hline(y=y * DEG, line={"dash": dash, "color": "gray", "width": 1}, row=2, col=1)
    fig.add_scatter(x=t, y=F.dtheta01(frames) / RPM, name="dtheta01", line={**line,
                    "color": "#9467bd"}, row=3, col=1)
    if envelope is not None:
        fig.add_scatter(x=envelope.t, y=envelope.envelope / RPM, name=f"{envelope.method} envelope",
                        line={**line, "color": "gray"}, row=3, col=1)
    for r, col in ((4, F.DELTA23), (5, F.DELTA34)):
        fig.add_hrect(y0=-p.b / 2 * 1e3, y1=p.b / 2 * 1e3, fillcolor="#1f77b4", opacity=0.12,
                      line_width=0, row=r, col=1)
        fig.add_scatter(x=t, y=frames[:, col] * 1e3, name=rows[r - 1].split()[0],
                        line={"width": 0.8, "color": "#1f77b4"}, row=r, col=1)
    for r, name in enumerate(rows, start=1):
        fig.update_yaxes(title_text=name, row=r, col=1)
        fig.add_vline(x=t_max, line={"color": "#9467bd", "width": 1, "dash": "dot"}, row=r, col=1)
    fig.update_xaxes(title_text="time (s)", row=len(rows), col=1)
    return _layout(fig, "Time histories (linked time axes; dashed: stage I/II, dotted: "
                   "stage II/III, shaded: +-b/2, dotted purple: t_max)", 1000)


def _modes(fig: go.Figure, natural_hz: Mapping[str, Sequence[float]], top: float, row: int,
           col: int) -> None:
    for stage, dash in zip(natural_hz, ("solid", "dot"), strict=False):
        for f in natural_hz[stage]:
            if f < top:
                fig.add_hline(y=f, line={"color": MODE_COLOUR, "width": 1, "dash": dash},
                              annotation_text=f"{f:.0f} Hz ({stage})",
                              annotation_font_color=MODE_COLOUR, annotation_position="top left",
                              row=row, col=col)


def spectrogram_figure(spec: Spectrogram, title: str, speed_rpm: np.ndarray,
                       natural_hz: Mapping[str, Sequence[float]], window: tuple[float, float],
                       orders: Sequence[float], clim: tuple[float, float],
                       bands: Sequence[tuple[str, float]]) -> go.Figure:
    """Heatmaps of the STFT in dB, one per band (zoom beside full band), one colour scale."""
    fig = make_subplots(rows=1, cols=len(bands), subplot_titles=[b[0] for b in bands],
                        horizontal_spacing=0.07)
    db = spec.db()
    for c, (_, top) in enumerate(bands, start=1):
        keep = spec.f <= top + (spec.f[1] - spec.f[0])
        fig.add_heatmap(x=spec.t, y=spec.f[keep], z=db[keep], coloraxis="coloraxis",
                        name=title, hovertemplate="t %{x:.3f} s<br>f %{y:.1f} Hz<br>"
                        "%{z:.1f} dB<extra></extra>", row=1, col=c)
        for k in orders:
            f = k * speed_rpm / 60.0
            fig.add_scatter(x=spec.t, y=np.where(f <= top, f, np.nan), mode="lines",
                            name=f"order {k:g}", showlegend=c == 1, legendgroup=f"o{k:g}",
                            line={"color": "white", "dash": "dash", "width": 1},
                            hovertemplate=f"order {k:g}: %{{y:.1f}} Hz<extra></extra>",
                            row=1, col=c)
        _modes(fig, natural_hz, top, 1, c)
        fig.update_yaxes(range=[0, top], title_text="frequency (Hz)" if c == 1 else None,
                         row=1, col=c)
        fig.update_xaxes(range=list(window), title_text="time (s)", row=1, col=c)
    fig.update_layout(coloraxis={"colorscale": "Magma", "cmin": clim[0], "cmax": clim[1],
                                 "colorbar": {"title": {"text": f"dB re 1 {spec.unit}"}}})
    fig = _layout(fig, title, 480)
    fig.update_layout(hovermode="closest")
    return fig


def campbell_figure(cbs: Sequence[Campbell], natural_hz: Mapping[str, Sequence[float]],
                    orders: Sequence[float], clim: tuple[float, float], fmax: float) -> go.Figure:
    fig = make_subplots(rows=1, cols=len(cbs), subplot_titles=[f"run-{c.direction}" for c in cbs],
                        horizontal_spacing=0.07)
    for c, cb in enumerate(cbs, start=1):
        keep = cb.f <= fmax + (cb.f[1] - cb.f[0])
        fig.add_heatmap(x=cb.speed_rpm, y=cb.f[keep], z=cb.db()[keep], coloraxis="coloraxis",
                        hovertemplate="%{x:.0f} rpm<br>%{y:.1f} Hz<br>%{z:.1f} dB<extra></extra>",
                        row=1, col=c)
        n = np.array([cb.speed_rpm[0], cb.speed_rpm[-1]])
        for k in orders:
            fig.add_scatter(x=n, y=k * n / 60.0, mode="lines", name=f"order {k:g}",
                            showlegend=c == 1, legendgroup=f"o{k:g}",
                            line={"color": ORDER_COLOURS.get(k, "white"), "dash": "dash"},
                            row=1, col=c)
        _modes(fig, natural_hz, fmax, 1, c)
        fig.update_yaxes(range=[0, fmax], title_text="frequency (Hz)" if c == 1 else None,
                         row=1, col=c)
        fig.update_xaxes(title_text="engine speed (rpm)", row=1, col=c)
    fig.update_layout(coloraxis={"colorscale": "Magma", "cmin": clim[0], "cmax": clim[1],
                                 "colorbar": {"title": {"text": f"dB re 1 {cbs[0].unit}"}}})
    fig = _layout(fig, "Campbell diagram of dtheta01 (largest amplitude per speed bin); dashed: "
                  "engine orders; cyan: clutch modes of the linearised model", 520)
    fig.update_layout(hovermode="closest")
    return fig


def order_figure(tracks: Sequence[OrderTrack], segs: Sequence[Segment],
                 marks: Sequence[Crossing]) -> go.Figure:
    fig = go.Figure()
    for tr in tracks:
        col = ORDER_COLOURS.get(tr.order)
        for n, seg in enumerate(segs):
            fig.add_scatter(x=tr.speed_rpm[seg.index], y=tr.amplitude[seg.index] / RPM,
                            mode="lines+markers", marker={"size": 4},
                            line={"color": col, "dash": "solid" if seg.direction == "up" else "dash"},
                            name=f"order {tr.order:g}, run-{seg.direction} {n + 1}",
                            customdata=tr.t[seg.index],
                            hovertemplate="%{x:.0f} rpm, %{y:.2f} rpm at t %{customdata:.3f} s"
                            "<extra>%{fullData.name}</extra>")
    for c in marks:
        fig.add_vline(x=c.rpm, line={"color": ORDER_COLOURS.get(c.order, "gray"), "width": 1,
                                     "dash": "dot"}, annotation_text=c.label,
                      annotation_textangle=-90, annotation_font_size=9)
    fig.update_xaxes(title_text="engine (flywheel) speed (rpm)")
    fig.update_yaxes(title_text="dtheta01 amplitude (rpm)")
    fig = _layout(fig, "Order tracks of dtheta01 per monotonic segment (solid run-up, dashed "
                  "run-down); dotted: order k meets a clutch mode", 520)
    fig.update_layout(hovermode="closest")
    return fig


def envelope_figure(env: Envelope, dtheta01: np.ndarray, hilbert: Envelope | None) -> go.Figure:
    fig = go.Figure()
    fig.add_scatter(x=env.t, y=dtheta01 / RPM, name="dtheta01", line={"color": "#555",
                                                                      "width": 0.8})
    fig.add_scatter(x=env.t, y=env.envelope / RPM, name=f"peak-hold envelope "
                    f"({env.hold_s * 1e3:.0f} ms)", line={"color": "#d62728"})
    if hilbert is not None:
        fig.add_scatter(x=hilbert.t, y=hilbert.envelope / RPM, name="Hilbert envelope "
                        "(reference)", line={"color": "#1f77b4", "dash": "dot", "width": 1})
    fig.add_scatter(x=[env.t_peak], y=[env.peak / RPM], mode="markers+text", name="max",
                    text=[f"max {env.peak / RPM:.1f} rpm at {env.t_peak:.3f} s"],
                    textposition="middle right", marker={"color": "#d62728", "size": 8})
    fig.update_xaxes(title_text="time (s)")
    fig.update_yaxes(title_text="dtheta01 (rpm)")
    return _layout(fig, "Clutch relative speed and its envelope", 450)
