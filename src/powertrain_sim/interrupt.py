"""SIGINT and SIGTERM as a flag that long loops check at safe points.

Why: an exception raised from a signal handler lands in whatever bytecode runs at that
moment, e.g. between a bag write and the update of its offsets, and leaves a file that no
reader can open. Here the handler only sets a flag; loops (the node's wait, ``estimate``'s
blocks, a process pool's wait) look at it between units of work and wind down, closing
what they wrote. A second signal of either kind restores the default action, so a user
who presses Ctrl-C twice still stops a process that hangs.
"""

from __future__ import annotations

import signal
import time
from collections.abc import Iterator
from contextlib import contextmanager
from types import FrameType

# A plain list, not a threading.Event: the handler runs on the main thread between two
# bytecodes, possibly inside the Event's own lock, which it would then wait for forever.
_signum: list[int] = []
_immediate: list[bool] = []  # inside ``immediate()``: the handler raises
SIGNALS = (signal.SIGINT, signal.SIGTERM)


class Interrupted(Exception):  # noqa: N818 (reads as the state, like KeyboardInterrupt)
    """Raised by ``check`` at a safe point after a SIGINT or SIGTERM."""

    def __init__(self, signum: int) -> None:
        super().__init__(f"interrupted by {signal.Signals(signum).name}")
        self.signum = signum

    @property
    def exit_code(self) -> int:
        return 128 + self.signum  # the shell's convention: 130 for SIGINT, 143 for SIGTERM


def _handler(signum: int, _frame: FrameType | None) -> None:
    if _signum:  # the second signal: the default action (ends the process)
        for s in SIGNALS:
            signal.signal(s, signal.SIG_DFL)
        signal.raise_signal(signum)
        return
    _signum.append(signum)
    if _immediate:
        raise Interrupted(signum)


def install() -> None:
    """Route SIGINT and SIGTERM to the flag (main thread only, as Python requires)."""
    for s in SIGNALS:
        signal.signal(s, _handler)


def requested() -> bool:
    """True once a SIGINT or SIGTERM has arrived."""
    return bool(_signum)


def signum() -> int | None:
    """The first signal received, if any."""
    return _signum[0] if _signum else None


def check() -> None:
    """Raise ``Interrupted`` if a signal has arrived: call it where stopping is safe."""
    if _signum:
        raise Interrupted(_signum[0])


def wait(timeout_s: float) -> bool:
    """Sleep up to ``timeout_s``; True (within 50 ms) when a signal arrives meanwhile."""
    end = time.monotonic() + timeout_s
    while not _signum and (left := end - time.monotonic()) > 0:
        time.sleep(min(left, 0.05))
    return bool(_signum)


@contextmanager
def immediate() -> Iterator[None]:
    """Within the block a signal raises ``Interrupted`` at once, wherever the main thread is:
    for pure computation (sweeps, figures) whose partial results are thrown away and
    whose output folder ``fsutil.replacing`` restores, where waiting for a safe point would
    take seconds. Compiled code (numba) runs on until it returns to Python."""
    check()
    _immediate.append(True)
    try:
        yield
    finally:
        _immediate.pop()


def reset() -> None:
    """Forget a signal (tests, and commands that handled it and go on)."""
    _signum.clear()
