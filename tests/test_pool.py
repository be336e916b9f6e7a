"""The one process pool (pool.run_parallel): order, progress, errors, and a prompt stop on a
real signal with the workers gone."""

from __future__ import annotations

import itertools
import os
import signal
import threading
import time
from pathlib import Path

import pytest

from powertrain_sim import interrupt
from powertrain_sim.pool import run_parallel


def _square(x: int) -> int:
    return x * x


def _fail_on_three(x: int) -> int:
    if x == 3:
        raise ValueError("case 3 failed")
    return x


def _mark_and_sleep(job: tuple[str, float]) -> int:
    """Leave this worker's pid in the folder, then sleep far longer than any test."""
    folder, seconds = job
    Path(folder, str(os.getpid())).touch()
    time.sleep(seconds)
    return os.getpid()


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return True


def _signal_when_started(folder: Path, signum: int) -> threading.Thread:
    """A thread that sends ``signum`` to this process once a worker has left its pid."""
    def run() -> None:
        end = time.monotonic() + 60
        while not any(folder.iterdir()) and time.monotonic() < end:
            time.sleep(0.02)
        os.kill(os.getpid(), signum)
    th = threading.Thread(target=run, daemon=True)
    th.start()
    return th


def test_results_in_job_order_with_progress() -> None:
    seen: list[tuple[float, float]] = []
    jobs = list(range(11))
    out = run_parallel(_square, jobs, workers=2, chunksize=3,
                       progress=lambda d, t: seen.append((d, t)))
    assert out == [j * j for j in jobs]
    assert [t for _, t in seen] == [11] * 4  # one call per chunk: 3 + 3 + 3 + 2 jobs
    done = [0] + [d for d, _ in seen]
    assert sorted(b - a for a, b in itertools.pairwise(done)) == [2, 3, 3, 3]
    assert run_parallel(_square, []) == []
    with pytest.raises(ValueError, match="chunksize"):
        run_parallel(_square, jobs, chunksize=0)


def test_a_failing_case_raises_its_error() -> None:
    with pytest.raises(ValueError, match="case 3 failed"):
        run_parallel(_fail_on_three, list(range(6)), workers=2)


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_signal_stops_the_pool_promptly_and_ends_the_workers(tmp_path: Path, signum: int) -> None:
    old = {s: signal.getsignal(s) for s in interrupt.SIGNALS}
    interrupt.reset()
    interrupt.install()
    try:
        th = _signal_when_started(tmp_path, signum)
        jobs = [(str(tmp_path), 120.0)] * 6  # 2 running, 4 queued; each far beyond the test
        t0 = time.monotonic()
        with pytest.raises(interrupt.Interrupted) as err:
            run_parallel(_mark_and_sleep, jobs, workers=2)
        elapsed = time.monotonic() - t0
        th.join(5)
    finally:
        for s, h in old.items():
            signal.signal(s, h)
        interrupt.reset()
    assert err.value.signum == signum
    assert elapsed < 10.0  # generous: the pool stops within about a second of the signal
    pids = [int(p.name) for p in tmp_path.iterdir()]
    assert pids, "no worker started"
    assert not [p for p in pids if _alive(p)]  # terminated and reaped, not left sleeping


def test_ctrl_c_without_the_flag_handler_still_ends_the_workers(tmp_path: Path) -> None:
    """Where ``interrupt`` is not installed, SIGINT is Python's KeyboardInterrupt: the same
    clean-up, the exception passed on."""
    old = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        th = _signal_when_started(tmp_path, signal.SIGINT)
        with pytest.raises(KeyboardInterrupt):
            run_parallel(_mark_and_sleep, [(str(tmp_path), 120.0)] * 4, workers=2)
        th.join(5)
    finally:
        signal.signal(signal.SIGINT, old)
    pids = [int(p.name) for p in tmp_path.iterdir()]
    assert pids and not [p for p in pids if _alive(p)]


def test_workers_ignore_sigint(tmp_path: Path) -> None:
    """Ctrl-C reaches the whole process group; a worker must not die of it (nor print a
    traceback): only the parent decides. Here SIGINT goes to the worker alone."""
    def hit_worker() -> None:
        end = time.monotonic() + 60
        while not any(tmp_path.iterdir()) and time.monotonic() < end:
            time.sleep(0.02)
        os.kill(int(next(tmp_path.iterdir()).name), signal.SIGINT)
    th = threading.Thread(target=hit_worker, daemon=True)
    th.start()
    (pid,) = run_parallel(_mark_and_sleep, [(str(tmp_path), 1.0)], workers=1)
    th.join(5)
    assert pid == int(next(tmp_path.iterdir()).name)
