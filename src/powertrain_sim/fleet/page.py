"""fleet.html: distributions and trends of the metrics per vehicle, the worst bags linked to
their reports, the failed bags with their errors. One file (plotly.js inlined)."""

from __future__ import annotations

import datetime as dt
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from .. import __version__
from ..fsutil import atomic_write_text
from ..report.html import esc, fmt, page, table

PLOTTED = (("theta01_dot_pp_rpm", "dtheta01 peak-to-peak (rpm)"),
           ("rattle_23_pct", "rattle_23, headset pair (%)"),
           ("rattle_34_pct", "rattle_34, unloaded pair (%)"),
           ("t_max_s", "t_max (s)"))
WORST = 10


def _when(r: dict[str, Any]) -> Any:
    if r.get("start_ns") is not None:
        return dt.datetime.fromtimestamp(r["start_ns"] / 1e9, tz=dt.UTC)
    return r.get("date")


def _figures(ok: list[dict[str, Any]]) -> str:
    import plotly.graph_objects as go
    from plotly.subplots import make_subplots

    from ..report.interactive import Embedder

    vehicles = sorted({r.get("vehicle") or "unknown" for r in ok})
    by = {v: [r for r in ok if (r.get("vehicle") or "unknown") == v] for v in vehicles}
    dist = make_subplots(rows=1, cols=len(PLOTTED), subplot_titles=[t for _, t in PLOTTED])
    trend = make_subplots(rows=len(PLOTTED), cols=1, shared_xaxes=True, vertical_spacing=0.04,
                          subplot_titles=[t for _, t in PLOTTED])
    for n, v in enumerate(vehicles):
        rows = sorted(by[v], key=lambda r: (str(_when(r)), r["bag"]))
        colour = f"hsl({(n * 137) % 360},60%,45%)"
        names = [r["bag"] for r in rows]
        for c, (key, _) in enumerate(PLOTTED, start=1):
            y = [r.get(key) for r in rows]
            dist.add_trace(go.Box(y=y, name=v, legendgroup=v, showlegend=c == 1, boxpoints="all",
                                  jitter=0.4, marker={"color": colour}, text=names,
                                  hovertemplate="%{text}: %{y:.4g}<extra>" + esc(v) + "</extra>"),
                           row=1, col=c)
            trend.add_trace(go.Scatter(x=[_when(r) for r in rows], y=y, name=v, legendgroup=v,
                                       showlegend=c == 1, mode="lines+markers", text=names,
                                       line={"color": colour, "width": 1},
                                       hovertemplate="%{text}: %{y:.4g}<extra>" + esc(v)
                                       + "</extra>"), row=c, col=1)
    for fig, title, height in ((dist, "Distribution per vehicle (each point a bag)", 480),
                               (trend, "Over time (bag start, UTC), per vehicle", 900)):
        fig.update_layout(title={"text": title, "font": {"size": 14}}, height=height,
                          template="plotly_white", margin={"l": 70, "r": 30, "t": 70, "b": 60})
    embed = Embedder()
    return embed(dist) + embed(trend)


def _link(r: dict[str, Any]) -> str:
    return f'<a href="{esc(r["report"])}">{esc(r["bag"])}</a>' if r.get("report") else esc(r["bag"])


def _worst(ok: list[dict[str, Any]], key: str, label: str) -> str:
    top = sorted((r for r in ok if r.get(key) is not None), key=lambda r: -float(r[key]))[:WORST]
    head = ("bag", "vehicle", "date", *(lbl for _, lbl in PLOTTED))
    body = "".join("<tr><td>" + _link(r) + "</td>" + "".join(
        f"<td>{fmt(r.get(k))}</td>" for k in ("vehicle", "date", *(k for k, _ in PLOTTED)))
        + "</tr>" for r in top)
    return (f"<h3>By {esc(label)}</h3><table><tr>" + "".join(f"<th>{esc(h)}</th>" for h in head)
            + f"</tr>{body}</table>")


def write_page(rows: Sequence[dict[str, Any]], out: Path, summary: str) -> Path:
    bags = [r for r in rows if r.get("row") == "bag"]
    ok = [r for r in bags if r.get("status") == "ok"]
    failed = [r for r in bags if r.get("status") != "ok"]
    events: dict[str, int] = {}
    for r in rows:
        if r.get("row") != "bag":
            events[r["row"]] = events.get(r["row"], 0) + 1
    overview = (f"<p>{esc(summary)}.</p><p>Events: "
                + (", ".join(f"{n} {esc(k)}" for k, n in sorted(events.items())) or "none")
                + ". The table: <code>fleet.parquet</code>, <code>fleet.csv</code> (a row per "
                "bag and per event). Metrics over each bag's analysis window (its first "
                "start-up, else the whole recording), as <code>analyze</code> reports them.</p>")
    sections = [("Summary", overview)]
    if ok:
        sections.append(("Distributions and trends", _figures(ok)))
        sections.append(("Worst bags", _worst(ok, "rattle_23_pct", "rattle_23")
                         + _worst(ok, "rattle_34_pct", "rattle_34")
                         + _worst(ok, "theta01_dot_pp_rpm", "dtheta01 peak-to-peak")))
    sections.append((f"Failed bags ({len(failed)})",
                     table(("bag", "path", "error"), ((r["bag"], r.get("bag_path"), r.get("error"))
                                                      for r in failed)) if failed else
                     "<p>None.</p>"))
    path = out / "fleet.html"
    atomic_write_text(path, page(f"Fleet: {len(bags)} bags", sections, __version__))
    return path
