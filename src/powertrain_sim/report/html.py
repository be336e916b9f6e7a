"""Self-contained HTML pages: images embedded as base64 PNG, inline CSS, no external assets."""

from __future__ import annotations

import base64
import datetime as dt
import html
from collections.abc import Iterable, Sequence
from typing import Any

CSS = """body{font-family:system-ui,sans-serif;max-width:1200px;margin:2em auto;padding:0 1em;
color:#222}h1{font-size:1.6em}h2{font-size:1.25em;border-bottom:1px solid #ccc;margin-top:2em}
table{border-collapse:collapse;margin:.6em 0}td,th{border:1px solid #ccc;padding:.25em .6em;
text-align:right}th{background:#f3f3f3}td:first-child,th:first-child{text-align:left}
img{max-width:100%;border:1px solid #ddd;margin:.4em 0}.note{color:#555;font-size:.92em}
details{margin:.6em 0}code{background:#f3f3f3;padding:0 .2em}"""


def esc(x: Any) -> str:
    return html.escape(str(x))


def fmt(x: Any) -> str:
    """Numbers to 4 significant digits, None as a dash."""
    if x is None:
        return "-"
    if isinstance(x, float):
        return f"{x:.4g}"
    return esc(x)


def table(header: Sequence[str], rows: Iterable[Sequence[Any]]) -> str:
    head = "".join(f"<th>{esc(h)}</th>" for h in header)
    body = "".join("<tr>" + "".join(f"<td>{fmt(c)}</td>" for c in r) + "</tr>" for r in rows)
    return f"<table><tr>{head}</tr>{body}</table>"


def image(png: bytes, alt: str) -> str:
    return f'<img alt="{esc(alt)}" src="data:image/png;base64,{base64.b64encode(png).decode()}">'


def page(title: str, sections: Sequence[tuple[str, str]], version: str) -> str:
    """A complete page: title, then (heading, html body) sections."""
    when = dt.datetime.now(tz=dt.UTC).strftime("%Y-%m-%d %H:%M UTC")
    body = "".join(f"<h2>{esc(h)}</h2>{b}" for h, b in sections)
    return (f"<!DOCTYPE html><html lang=\"en\"><head><meta charset=\"utf-8\"><title>{esc(title)}"
            f"</title><style>{CSS}</style></head><body><h1>{esc(title)}</h1>"
            f"<p class=\"note\">powertrain_sim {esc(version)}, generated {when}</p>{body}"
            "</body></html>")
