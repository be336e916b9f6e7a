"""How the report shows spectra: frequency range, dB range and colour limits.

Colour scale: one per unit across the whole report (dB re 1 rad/s, dB re 1 m/s, ... do not
compare with each other, so a scale shared across units would leave the m/s spectrograms
black), shared by the zoomed and full-band views, the Campbell diagram and, in ``compare``,
both models. By default its top is the largest value shown in that unit and it spans
``db_range`` below; ``clim`` fixes it (all units, or one unit) so that two reports compare.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np

from ..signals.spectra import Spectrogram

ZOOM_HZ = 200.0  # the clutch modes (12, 52 Hz) and orders 2-6 up to ~2000 rpm
DB_RANGE = 60.0


@dataclass(frozen=True)
class SpectrumView:
    """``fmax`` (Hz; None: Nyquist) bounds every frequency axis; ``zoom_hz`` the zoomed view
    beside the full band (not drawn when fmax is below it); ``clim`` maps a unit (or "" for
    every unit without one of its own) to fixed (low, high) dB."""

    fmax: float | None = None
    zoom_hz: float = ZOOM_HZ
    db_range: float = DB_RANGE
    clim: dict[str, tuple[float, float]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.fmax is not None and not self.fmax > 0:
            raise ValueError(f"fmax must be > 0 Hz, got {self.fmax!r}")
        if not self.db_range > 0:
            raise ValueError(f"dB range must be > 0, got {self.db_range!r}")
        for unit, (lo, hi) in self.clim.items():
            if not lo < hi:
                raise ValueError(f"colour limits {lo:g} {hi:g}{' for ' + unit if unit else ''}: "
                                 "LOW must be below HIGH")

    def top_hz(self, spec: Spectrogram) -> float:
        """The full view's upper frequency: fmax, at most Nyquist."""
        nyq = float(spec.f[-1])
        return nyq if self.fmax is None else min(self.fmax, nyq)

    def bands(self, spec: Spectrogram) -> list[tuple[str, float]]:
        """(name, upper frequency) of the views to draw: the zoom and the full band."""
        top = self.top_hz(spec)
        if self.zoom_hz < top:
            return [(f"0-{self.zoom_hz:g} Hz", self.zoom_hz), (f"0-{top:g} Hz", top)]
        return [(f"0-{top:g} Hz", top)]


def colour_limits(spectra: Iterable[Spectrogram], view: SpectrumView,
                  window: tuple[float, float] | None = None) -> dict[str, tuple[float, float]]:
    """unit -> (low, high) dB for every unit among ``spectra`` (see module doc): the
    largest dB value shown (f <= the view's top, slices inside ``window``) and db_range
    below it, unless the view fixes it."""
    top: dict[str, float] = {}
    for s in spectra:
        sel_t = np.ones(s.t.size, bool) if window is None else (
            (s.t >= window[0]) & (s.t <= window[1]))
        if not sel_t.any():
            sel_t[:] = True
        db = s.db()[s.f <= view.top_hz(s)][:, sel_t]
        top[s.unit] = max(top.get(s.unit, -np.inf), float(db.max()))
    out = {}
    for unit, hi in top.items():
        fixed = view.clim.get(unit, view.clim.get(""))
        out[unit] = fixed if fixed is not None else (hi - view.db_range, hi)
    return out
