"""The benchmarks' reading of the machine's own tail: the hypervisor's steal from
/proc/stat and the paced loop that shows what it does to a slice of work."""

from __future__ import annotations

import sys

import pytest

from powertrain_sim.bench.host import machine_cpu, paced_loop_floor, steal_percent


def test_steal_percent_is_the_stolen_share_of_the_ticks_between_readings() -> None:
    assert steal_percent((10, 1000), (25, 1300)) == pytest.approx(5.0)
    assert steal_percent((10, 1000), (10, 1500)) == 0.0
    assert steal_percent(None, (10, 1000)) is None
    assert steal_percent((10, 1000), None) is None
    assert steal_percent((10, 1000), (10, 1000)) is None  # no tick passed: no share


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc/stat")
def test_machine_cpu_reads_a_steal_inside_a_growing_total() -> None:
    first = machine_cpu()
    assert first is not None
    _ = sum(range(2_000_000))  # some ticks pass
    second = machine_cpu()
    assert second is not None
    assert 0 <= first[0] <= first[1] and first[0] <= second[0] and first[1] <= second[1]
    share = steal_percent(first, second)
    assert share is None or 0.0 <= share <= 100.0


def test_paced_loop_slices_take_at_least_the_calibrated_work() -> None:
    r = paced_loop_floor(work_s=2e-4, period_s=1e-3, seconds=0.2)
    assert r["work_ms"] == pytest.approx(0.2) and r["period_ms"] == pytest.approx(1.0)
    p50, p99, worst = r["slice_p50_ms"], r["slice_p99_ms"], r["slice_max_ms"]
    assert p50 is not None and p99 is not None and worst is not None
    # calibrated on the least preempted trial: a slice cannot be much faster than the work
    assert 0.1 <= p50 <= p99 <= worst


def test_the_bench_package_helpers_survive_its_submodules() -> None:
    """A submodule named as one of the package's helpers replaces it on import (a module
    ``bench/machine.py`` once made ``bench.machine()`` a module, and ``bench startup``
    fail): every submodule imported, the helpers are still functions."""
    import importlib
    import pkgutil

    import powertrain_sim.bench as bench

    for mod in pkgutil.iter_modules(bench.__path__):
        importlib.import_module(f"{bench.__name__}.{mod.name}")
    assert isinstance(bench.machine(), str) and bench.machine()
