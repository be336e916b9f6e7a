"""Progress on a terminal: a tqdm bar on stderr that counts finished work.

``Stages`` splits one bar into weighted stages (their weights: rough shares of the run
time), each reporting its own (done, total) of finished units, so that a command of
several parts (``paper``: the sweeps, the spectra, the figures, the harmonic balance)
reaches 100 % when its last part ends, not when the first pool has been handed its jobs.
Disabled (every call a no-op) where stderr is not a terminal: logs and pipes stay clean.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable, Sequence
from typing import Any

Progress = Callable[[float, float], None]


def on_terminal() -> bool:
    return sys.stderr.isatty()


def _size() -> tuple[int, int]:
    try:
        size = os.get_terminal_size(sys.stderr.fileno())
    except (OSError, ValueError):
        return 0, 0
    return size.columns, size.lines


class Stages:
    """One bar over weighted stages; ``part(name)`` is the (done, total) callback of one."""

    def __init__(self, stages: Sequence[tuple[str, float]], enabled: bool | None = None,
                 desc: str = "") -> None:
        self.names = [n for n, _ in stages]
        w = [float(x) for _, x in stages]
        total = sum(w) or 1.0
        self.share = {n: x / total * 100.0 for n, x in zip(self.names, w, strict=True)}
        self.offset = {n: sum(w[:i]) / total * 100.0 for i, n in enumerate(self.names)}
        self.current = 0
        self.desc = desc
        self.bar: Any = None
        if on_terminal() if enabled is None else enabled:
            from tqdm import tqdm

            # a terminal that reports no size (a bare pty): 80 x 24, else tqdm hides the bar
            cols, rows = _size()
            self.bar = tqdm(total=100.0, file=sys.stderr, desc=desc or self.names[0],
                            bar_format="{desc}: {percentage:3.0f}%|{bar}| {elapsed}<{remaining}",
                            leave=False, dynamic_ncols=cols > 0, ncols=cols or 80,
                            nrows=rows or 24)

    @property
    def enabled(self) -> bool:
        return self.bar is not None

    def _set(self, name: str, pos: float) -> None:
        if self.bar is None:
            return
        label = f"{self.desc}: {name}" if self.desc else name
        if self.bar.desc != label:
            self.bar.set_description_str(label, refresh=False)
        self.bar.update(max(0.0, min(pos, 100.0) - self.bar.n))

    def part(self, name: str) -> Progress:
        """Callback for stage ``name``: (done, total) of its own units of work."""
        self.current = self.names.index(name)

        def report(done: float, total: float) -> None:
            frac = min(1.0, done / total) if total > 0 else 1.0
            self._set(name, self.offset[name] + self.share[name] * frac)
        return report

    def __call__(self, done: float, total: float) -> None:
        """(done, total) of the current stage: a ``Progress`` callback itself."""
        self.part(self.names[min(self.current, len(self.names) - 1)])(done, total)

    def advance(self) -> None:
        """The current stage is finished; the next begins."""
        name = self.names[min(self.current, len(self.names) - 1)]
        self._set(name, self.offset[name] + self.share[name])
        self.current += 1

    def close(self) -> None:
        if self.bar is not None:
            self.bar.refresh()  # the last state drawn, even inside tqdm's mininterval
            self.bar.close()
            self.bar = None


def bar(enabled: bool | None = None, desc: str = "") -> Stages:
    """A one-stage bar; its ``part`` callback is the (done, total) progress of the work."""
    return Stages([(desc or "running", 1.0)], enabled)


class Count:
    """A bar over whole units (bags): done / total, rate and ETA; a no-op where disabled."""

    def __init__(self, total: int, unit: str, enabled: bool | None = None, desc: str = "") -> None:
        self.bar: Any = None
        if on_terminal() if enabled is None else enabled:
            from tqdm import tqdm

            cols, rows = _size()
            self.bar = tqdm(total=total, file=sys.stderr, desc=desc, unit=f" {unit}",
                            leave=False, dynamic_ncols=cols > 0, ncols=cols or 80,
                            nrows=rows or 24, smoothing=0.1)

    def update(self, n: int = 1) -> None:
        if self.bar is not None:
            self.bar.update(n)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.refresh()
            self.bar.close()
            self.bar = None
