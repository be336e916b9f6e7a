"""The host's own share of a tail latency: the hypervisor's steal, and what it does to a
paced loop of pure Python with no DDS and no node in it.

On this project's 2-core VM the hypervisor takes 10-13 % of the machine's CPU time while one
core is a fifth busy (/proc/stat's steal), in slices of up to tens of milliseconds; a
stamp -> publish p99 of about a millisecond sits at that floor (docs/performance.md).
"""

from __future__ import annotations

import time

import numpy as np

from .timing import best_of


def machine_cpu() -> tuple[int, int] | None:
    """The CPU time the hypervisor stole from this machine and its total, in ticks summed
    over its CPUs (/proc/stat's first line: user nice system idle iowait irq softirq steal;
    guest time is already inside user and nice), or None where there is no /proc/stat."""
    try:
        with open("/proc/stat") as fh:
            fields = fh.readline().split()
    except OSError:
        return None
    if len(fields) < 9 or fields[0] != "cpu":
        return None
    ticks = [int(f) for f in fields[1:9]]
    return ticks[7], sum(ticks)


def steal_percent(before: tuple[int, int] | None, after: tuple[int, int] | None) -> float | None:
    """The share (%) of the machine's CPU time stolen between two ``machine_cpu`` readings;
    None without both, or when no tick passed."""
    if before is None or after is None or after[1] <= before[1]:
        return None
    return (after[0] - before[0]) / (after[1] - before[1]) * 100


def _spin(k: int) -> int:
    x = 0
    for i in range(k):
        x += i
    return x


def paced_loop_floor(work_s: float = 3e-4, period_s: float = 1e-3,
                     seconds: float = 10.0) -> dict[str, float | None]:
    """A loop doing ``work_s`` of pure Python every ``period_s`` (about the open-loop node's
    work a sample at 1 kHz), each slice timed: its p99 against its p50 is the preemption
    the node meets through no fault of its own. The work is calibrated on the fastest of a
    few trial runs (the least preempted), so a slice takes at least about ``work_s``."""
    trial = 2000
    fastest, _ = best_of(lambda: _spin(trial), 20)
    k = max(1, round(work_s / fastest * trial))
    slices = np.empty(max(1, round(seconds / period_s)))
    before = machine_cpu()
    t_next = time.perf_counter()
    for i in range(slices.size):
        t0 = time.perf_counter()
        _spin(k)
        slices[i] = time.perf_counter() - t0
        t_next += period_s
        if (delay := t_next - time.perf_counter()) > 0:
            time.sleep(delay)
    ms = slices * 1e3
    return {"work_ms": work_s * 1e3, "period_ms": period_s * 1e3,
            "slice_p50_ms": float(np.percentile(ms, 50)),
            "slice_p99_ms": float(np.percentile(ms, 99)), "slice_max_ms": float(ms.max()),
            "machine_steal_percent": steal_percent(before, machine_cpu())}
