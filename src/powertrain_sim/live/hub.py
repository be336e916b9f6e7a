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

import numpy as np

__all__ = ["HubHold"]

JUMP_NS = 1_000_000_000  # a hub stamp this far behind the latest held: time went back


class HubHold:
    """The hub samples received, and their values at flywheel stamps (int64 ns, rad/s)."""

    def __init__(self, max_age_ns: int, keep: int = 64) -> None:
        if max_age_ns < 0:
            raise ValueError(f"max_age_ns must be >= 0, got {max_age_ns!r}")
        self.max_age_ns = int(max_age_ns)
        self._keep = keep
        self._ns = np.empty(0, dtype=np.int64)  # sorted by stamp
        self._w = np.empty(0)
        self.received = 0
        self.used = 0  # flywheel samples that got a hub value
        self.missing = 0  # flywheel samples stepped without one (predict only)
        self.last_ok: bool | None = None  # whether the latest flywheel sample got one

    def add(self, stamps_ns: np.ndarray, omega1: np.ndarray) -> None:
        """Hub samples (any order; non-finite speeds are ignored)."""
        ns = np.asarray(stamps_ns, dtype=np.int64).reshape(-1)
        w = np.broadcast_to(np.asarray(omega1, dtype=np.float64), ns.shape)
        ok = np.isfinite(w)
        self.received += int(ok.sum())
        if not ok.any():
            return
        ns, w = ns[ok], w[ok]
        if self._ns.size and int(ns.min()) < int(self._ns[-1]) - JUMP_NS:
            self._ns, self._w = self._ns[:0], self._w[:0]  # time went back: start over
        ns, w = np.concatenate([self._ns, ns]), np.concatenate([self._w, w])
        if ns.size > 1 and np.any(np.diff(ns) < 0):
            order = np.argsort(ns, kind="stable")
            ns, w = ns[order], w[order]
        self._ns, self._w = ns[-self._keep:], w[-self._keep:]

    def at(self, stamps_ns: np.ndarray) -> np.ndarray:
        """The hub speed for each flywheel stamp: the latest hub sample at or before it and
        at most ``max_age_ns`` older, else NaN."""
        ns = np.asarray(stamps_ns, dtype=np.int64).reshape(-1)
        out = np.full(ns.shape, np.nan)
        if self._ns.size:
            j = np.searchsorted(self._ns, ns, side="right") - 1
            ok = (j >= 0) & (ns - self._ns[np.maximum(j, 0)] <= self.max_age_ns)
            out[ok] = self._w[j[ok]]
        n_ok = int(np.isfinite(out).sum())
        self.used += n_ok
        self.missing += ns.size - n_ok
        if ns.size:
            self.last_ok = bool(np.isfinite(out[-1]))
        return out
