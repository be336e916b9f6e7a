"""The events of an analysed bag, as rows of the fleet table.

Where the analysis lists its events (``Analysis.events``: start-ups, shut-downs and rattle
episodes, issue 13), those are taken as they are. Otherwise the start-ups come from the
analysis' own detector (``signals.events.StartupDetector``, as ``analyze`` finds its
window) and the shut-downs from ``shutdowns`` below, the mirror rule, until the analysis
has its own (then this fallback goes).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..models import frame as F
from ..report.analyze import Analysis
from ..signals.events import StartupDetector
from ..signals.inputs import RPM
from ..signals.metrics import transient_metrics

REST_SPEED = 50 * RPM  # StartupDetector's defaults
IDLE_SPEED = 600 * RPM


def bag_events(a: Analysis) -> list[dict[str, Any]]:
    """Every event of the whole recording, in time order, each with its "kind"."""
    listed = getattr(a, "events", None)
    if listed is not None:
        return [dict(e) for e in listed]
    fr = a.frames
    out = [{"kind": "start-up", **e.to_json()} for e in StartupDetector(a.params.b).update(fr)]
    out += shutdowns(fr, a.params.b)
    out.sort(key=lambda e: float(e["t_start_s"]))
    return out


def shutdowns(fr: np.ndarray, b: float, rest_speed: float = REST_SPEED,
              idle_speed: float = IDLE_SPEED) -> list[dict[str, Any]]:
    """Falls from idle to rest: from the last frame at or above ``idle_speed`` to the first
    frame below ``rest_speed`` after it; metrics (Eqs. 8-9) over that window."""
    t, w = fr[:, F.T], fr[:, F.OMEGA0]
    above = np.flatnonzero(w >= idle_speed)
    rest = np.flatnonzero(w < rest_speed)
    out: list[dict[str, Any]] = []
    i = 0
    while True:
        nxt = above[above >= i]
        if nxt.size == 0:
            break
        r = rest[rest > nxt[0]]
        if r.size == 0:
            break
        start = int(above[above < r[0]][-1])
        window = (float(t[start]), float(t[r[0]]))
        m = transient_metrics(fr, b, window).to_json()
        out.append({"kind": "shut-down", "t_start_s": window[0], "t_end_s": window[1], **m})
        i = int(r[0]) + 1
    return out
