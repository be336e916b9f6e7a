"""The live observer's hub speed at each flywheel sample: the latest one, if recent enough.

The measured clutch-hub speed arrives on its own topic, asynchronously from the flywheel
(docs/node.md, "Observer mode"). The node does not wait for it: each flywheel sample is
stepped when it arrives, with the hub speed of the latest hub sample whose stamp is at or
before the flywheel's and at most ``max_age_ns`` older (a zero-order hold), else NaN (the
observer only predicts at that sample). A hub sample stamped after the flywheel sample is
kept for the later ones; one stamped over a second before the latest held (time went
back: a loop, a restarted publisher) drops those held. No added latency; the cost is a
measurement up to ``max_age_ns`` old taken as the current one.
"""

from __future__ import annotations

import math
from bisect import bisect_right

import numpy as np

__all__ = ["HubHold"]

JUMP_NS = 1_000_000_000  # a hub stamp this far behind the latest held: time went back


class HubHold:
    """The hub samples received, and their values at flywheel stamps (int64 ns, rad/s).

    Plain Python lists, not numpy: the node calls it with one message at a time, where
    numpy's per-call overhead made ``add`` and ``at`` cost 61 us a sample (12 us on lists,
    measured in one run beside a test suite)."""

    def __init__(self, max_age_ns: int, keep: int = 64) -> None:
        if max_age_ns < 0:
            raise ValueError(f"max_age_ns must be >= 0, got {max_age_ns!r}")
        self.max_age_ns = int(max_age_ns)
        self._keep = keep
        self._ns: list[int] = []  # sorted by stamp
        self._w: list[float] = []
        self.received = 0
        self.used = 0  # flywheel samples that got a hub value
        self.missing = 0  # flywheel samples stepped without one (predict only)
        self.last_ok: bool | None = None  # whether the latest flywheel sample got one

    def add(self, stamps_ns: np.ndarray, omega1: np.ndarray) -> None:
        """Hub samples (any order; non-finite speeds are ignored)."""
        ns = np.asarray(stamps_ns, dtype=np.int64).reshape(-1).tolist()
        w = np.asarray(omega1, dtype=np.float64).reshape(-1).tolist()
        if len(w) == 1:
            w *= len(ns)
        new = [(a, b) for a, b in zip(ns, w, strict=True) if math.isfinite(b)]
        self._add(new)

    def add_one(self, stamp_ns: int, omega1: float) -> None:
        """One hub sample (the node's usual call: no arrays)."""
        if not math.isfinite(omega1):
            return
        held = self._ns
        if held and held[-1] <= stamp_ns:  # in order after the held: the usual case
            self.received += 1
            held.append(stamp_ns)
            self._w.append(omega1)
            if len(held) > self._keep:
                del held[0], self._w[0]
        else:
            self._add([(stamp_ns, omega1)])

    def _add(self, new: list[tuple[int, float]]) -> None:
        self.received += len(new)
        if not new:
            return
        if self._ns and min(a for a, _ in new) < self._ns[-1] - JUMP_NS:
            self._ns, self._w = [], []  # time went back: start over
        if self._ns and new[0][0] >= self._ns[-1] and all(
                new[k][0] <= new[k + 1][0] for k in range(len(new) - 1)):
            self._ns += [a for a, _ in new]  # in order after the held: the usual case
            self._w += [b for _, b in new]
        else:  # stable: of equal stamps, the one received first stays first
            both = sorted([*zip(self._ns, self._w, strict=True), *new], key=lambda p: p[0])
            self._ns, self._w = [a for a, _ in both], [b for _, b in both]
        if len(self._ns) > self._keep:
            del self._ns[:-self._keep], self._w[:-self._keep]

    def at(self, stamps_ns: np.ndarray) -> np.ndarray:
        """The hub speed for each flywheel stamp: the latest hub sample at or before it and
        at most ``max_age_ns`` older, else NaN."""
        held, w, age = self._ns, self._w, self.max_age_ns
        out = []
        for s in np.asarray(stamps_ns, dtype=np.int64).reshape(-1).tolist():
            j = bisect_right(held, s) - 1
            out.append(w[j] if j >= 0 and s - held[j] <= age else math.nan)
        n_ok = sum(not math.isnan(v) for v in out)
        self.used += n_ok
        self.missing += len(out) - n_ok
        if out:
            self.last_ok = not math.isnan(out[-1])
        return np.array(out, dtype=np.float64)
