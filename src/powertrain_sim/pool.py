"""Independent cases over the local cores, with progress and a prompt stop on a signal.

``run_parallel(fn, jobs)`` is the one process pool of the package (the vehicle sweeps, the
SDOF grid, the HBM comparison). Why not a bare ``ProcessPoolExecutor``: on Ctrl-C its
``with`` block waits for every queued case, and each worker prints a KeyboardInterrupt
traceback of its own. Here

- workers ignore SIGINT (a terminal sends it to the whole process group) and take SIGTERM
  with the default action (a forked worker would otherwise inherit the parent's
  ``interrupt`` handler, which only sets a flag);
- the parent waits on the futures in short slices and looks at ``interrupt.requested()``
  between them; on a signal (or a KeyboardInterrupt where ``interrupt`` is not installed,
  or a failing case) it cancels the pending cases, terminates the workers, reaps them and
  raises ``interrupt.Interrupted`` (or the case's exception), within about a second.
"""

from __future__ import annotations

import os
import signal
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from typing import Any, TypeVar

from . import interrupt

J = TypeVar("J")
R = TypeVar("R")
Progress = Callable[[float, float], None]

POLL_S = 0.1  # how often the parent looks at the interrupt flag
REAP_S = 2.0  # how long a terminated worker may take to exit before it is killed


def _worker_init() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    interrupt.reset()  # a forked worker starts with the parent's flag


def _chunk(fn: Callable[[Any], Any], jobs: Sequence[Any]) -> list[Any]:
    return [fn(j) for j in jobs]


def _stop(pool: ProcessPoolExecutor) -> None:
    """Cancel what has not started, end the workers (SIGTERM, then SIGKILL), reap them."""
    procs = list((getattr(pool, "_processes", None) or {}).values())
    manager = getattr(pool, "_executor_manager_thread", None)  # shutdown forgets it
    pool.shutdown(wait=False, cancel_futures=True)
    for p in procs:
        if p.is_alive():
            p.terminate()
    for p in procs:
        p.join(REAP_S)
        if p.is_alive():
            p.kill()
            p.join(REAP_S)
    # The pool's manager thread ends once its workers are gone: joined here, not left to
    # the interpreter's exit, where concurrent.futures (3.11) may write to the wake-up
    # pipe that thread is closing (OSError EBADF, a traceback after our one line; seen
    # once in a fresh-clone run of tests/test_interrupt_cli.py, 2026-12-25)
    if manager is not None:
        manager.join(REAP_S)


def run_parallel(fn: Callable[[J], R], jobs: Sequence[J], *, workers: int | None = None,
                 chunksize: int = 1, progress: Progress | None = None) -> list[R]:
    """``[fn(j) for j in jobs]`` over ``workers`` processes (default: the local cores, at most
    one per chunk); results in the order of ``jobs``.

    ``fn`` must be picklable (a module-level function). ``chunksize`` jobs go to a worker
    at a time (for many short cases). ``progress(done, total)`` is called in the parent
    after each chunk, with counts of jobs. Raises ``interrupt.Interrupted`` on SIGINT or
    SIGTERM (with ``interrupt`` installed), after the workers are gone.
    """
    if chunksize < 1:
        raise ValueError(f"chunksize {chunksize}: must be >= 1")
    chunks = [jobs[i:i + chunksize] for i in range(0, len(jobs), chunksize)]
    if not chunks:
        return []
    n = min(workers or os.cpu_count() or 1, len(chunks))
    out: list[list[R] | None] = [None] * len(chunks)
    pool = ProcessPoolExecutor(n, initializer=_worker_init)
    try:
        index: dict[Future[list[R]], int] = {pool.submit(_chunk, fn, c): i
                                              for i, c in enumerate(chunks)}
        pending: set[Future[list[R]]] = set(index)
        done_jobs = 0
        while pending:
            interrupt.check()
            finished, pending = wait(pending, timeout=POLL_S, return_when=FIRST_COMPLETED)
            for fut in finished:
                i = index[fut]
                out[i] = fut.result()  # a case's exception propagates (after _stop)
                done_jobs += len(chunks[i])
                if progress is not None:
                    progress(done_jobs, len(jobs))
    except BaseException:
        _stop(pool)
        raise
    pool.shutdown(wait=True)
    return [r for c in out for r in c]  # type: ignore[union-attr]
