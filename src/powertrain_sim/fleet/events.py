"""The events of an analysed bag, as rows of the fleet table."""

from __future__ import annotations

from typing import Any

from ..report.analyze import Analysis


def bag_events(a: Analysis) -> list[dict[str, Any]]:
    """Every event of the whole recording (``Analysis.events``: start-ups, shut-downs and
    rattle episodes, each with its "kind"), in time order."""
    return sorted((dict(e) for e in a.events), key=lambda e: float(e.get("t_start_s", 0.0)))
