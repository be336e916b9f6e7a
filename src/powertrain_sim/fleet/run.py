"""A fleet run on Dask: a local cluster of processes (default) or a running one.

The client submits one task per bag (``work.process_bag``), gathers the results as they
finish, and rewrites fleet.parquet/.csv every ``FLUSH_S`` and at the end, also after a
signal or an error: the table always holds what finished. A task that dies with its worker
(killed, out of memory) gives a failed row too. The bags and DIR must be on a path every
worker sees under the same name (docs/fleet.md).
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import signal
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .. import interrupt
from ..fsutil import atomic_write_text
from ..params import DrivelineParams
from . import keys
from .inputs import BagRef, FleetInputError
from .work import MODES, PLOTLY_JS, RESULT, BagJob, BagResult, process_bag, warm_up

FLUSH_S = 30.0  # the table is rewritten at least this often while bags finish
POLL_S = 0.1  # how often the client looks at the interrupt flag
MANIFEST = "fleet.json"  # marks a fleet folder (and says how it was made)


@dataclass(frozen=True)
class FleetOptions:
    out: Path
    params: DrivelineParams
    scheduler: str | None = None  # tcp://host:8786; None: a local cluster
    workers: int | None = None  # local cluster: processes (default: the cores)
    mode: str = "open-loop"
    keep_bags: bool = False
    force: bool = False


@dataclass
class FleetSummary:
    bags: int = 0
    ok: int = 0
    failed: int = 0
    reused: int = 0
    events: int = 0
    bag_seconds: float = 0.0  # input duration of the bags analysed in this run
    wall_s: float = 0.0
    work_s: float = 0.0  # sum of the per-bag work (analysed in this run)
    cpu_s: float = 0.0  # its CPU time
    workers: int = 0
    start_s: float = 0.0  # cluster start and the workers' warm-up, within wall_s
    finish_s: float = 0.0  # the last table and the page, within wall_s
    interrupted: bool = False
    files: list[str] = field(default_factory=list)
    results: list[BagResult] = field(default_factory=list, repr=False)

    def to_json(self) -> dict[str, Any]:
        return {k: v for k, v in self.__dict__.items() if k != "results"}

    def line(self) -> str:
        done = self.ok + self.failed
        rate = self.bag_seconds / self.wall_s if self.wall_s > 0 else 0.0
        return (f"fleet: {done}/{self.bags} bags: {self.ok} ok, {self.failed} failed, "
                f"{self.reused} reused from earlier runs; {self.events} events; "
                f"{self.bag_seconds:.0f} bag-s analysed in {self.wall_s:.1f} s "
                f"({rate:.1f} bag-s/s) on {self.workers} workers"
                + ("; INTERRUPTED" if self.interrupted else ""))


def settings(opts: FleetOptions) -> dict[str, Any]:
    """What changes a bag's result besides its content and the software."""
    return {"mode": opts.mode}


@contextlib.contextmanager
def _client(opts: FleetOptions) -> Iterator[Any]:
    try:
        import dask
        from dask.distributed import Client, LocalCluster
    except ImportError:
        raise FleetInputError("fleet needs Dask: pip install 'powertrain_sim[fleet]'") from None

    if opts.scheduler is not None:
        with Client(opts.scheduler, timeout="30s") as client:
            yield client
        return
    # the workers (and their nannies) ignore SIGINT, which a terminal sends to the whole
    # process group: the client alone decides, and stops them in order
    old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        # no dashboard, so nobody reads the workers' statistical profiler, which samples
        # every 10 ms: a cost in bags that are mostly Python (analysis, report). The
        # scheduler's HTTP server (health routes) starts anyway, on 8787 unless told: with
        # another cluster on the machine (a second fleet) it warned "Port 8787 is already
        # in use" on stderr. A free port on localhost instead.
        with dask.config.set({"distributed.worker.profile.enabled": False}):
            cluster = LocalCluster(n_workers=opts.workers or os.cpu_count() or 1,
                                   threads_per_worker=1, processes=True,
                                   dashboard_address="127.0.0.1:0",
                                   scheduler_kwargs={"dashboard": False},
                                   silence_logs=logging.ERROR, scheduler_port=0)
    finally:
        signal.signal(signal.SIGINT, old)
    try:
        with Client(cluster) as client:
            yield client
    finally:
        cluster.close()


def prepare(out: Path) -> None:
    """DIR, DIR/bags and the one plotly.js the per-bag reports load."""
    (out / "bags").mkdir(parents=True, exist_ok=True)
    js = out / PLOTLY_JS
    if not js.is_file():
        from plotly.offline import get_plotlyjs

        atomic_write_text(js, get_plotlyjs())


def run_fleet(bags: list[BagRef], opts: FleetOptions,
              progress: Callable[[int], None] | None = None) -> FleetSummary:
    """Every bag through ``process_bag`` on the cluster; the table and page written at the
    end (also on Interrupted, which is re-raised after that)."""
    from . import page, table

    if opts.mode not in MODES:
        raise ValueError(f"--mode {opts.mode}: one of {', '.join(MODES)}")
    t0 = time.perf_counter()
    start_wall = time.time()
    out = opts.out.resolve()
    prepare(out)
    chash = keys.config_hash(opts.params, settings(opts))
    meta = {"software_version": keys.software_version(), "config_hash": chash,
            "param_hash": keys.param_hash(opts.params), "mode": opts.mode}
    atomic_write_text(out / MANIFEST, json.dumps({**meta, "params": opts.params.to_dict()},
                                                 indent=1) + "\n")
    jobs = [BagJob(str(b.path), b.name, str(out), opts.params, chash, opts.mode,
                   opts.keep_bags, opts.force, b.vehicle, b.date) for b in bags]
    s = FleetSummary(bags=len(jobs))
    done: dict[int, BagResult] = {}

    def flush() -> None:
        rows = [r for i in sorted(done) for r in done[i].rows]
        s.files = [str(p) for p in table.write_table(rows, out, meta)]

    try:
        with _client(opts) as client:
            s.workers = _count_workers(client)
            client.run(warm_up, opts.params)
            s.start_s = time.perf_counter() - t0
            _gather(client, jobs, done, s, flush, progress)
    except interrupt.Interrupted:
        s.interrupted = True
        raise
    finally:
        _late(jobs, done, start_wall)
        _tally(s, done)
        t1 = time.perf_counter()
        s.wall_s = t1 - t0
        flush()
        rows = [r for i in sorted(done) for r in done[i].rows]
        s.files.append(str(page.write_page(rows, out, s.line())))
        s.finish_s = time.perf_counter() - t1
        s.wall_s = time.perf_counter() - t0
    return s


def _late(jobs: list[BagJob], done: dict[int, BagResult], since: float) -> None:
    """After a stop: the bags whose result.json this run wrote but whose result the client
    did not gather (they finished while it stopped) go into the table too."""
    for i, job in enumerate(jobs):
        if i in done:
            continue
        path = Path(job.out) / "bags" / job.name / RESULT
        try:
            if path.stat().st_mtime < since:
                continue
            rows = json.loads(path.read_text())["rows"]
        except (OSError, ValueError, KeyError):
            continue
        if rows and rows[0].get("config_hash") == job.config_hash:
            done[i] = BagResult(rows, False, float(rows[0].get("work_s") or 0.0), 0)


def _count_workers(client: Any) -> int:
    try:
        return len(client.scheduler_info(n_workers=-1)["workers"])
    except Exception:  # an old scheduler: the count is for the summary only
        return 0


def _gather(client: Any, jobs: list[BagJob], done: dict[int, BagResult], s: FleetSummary,
            flush: Callable[[], None], progress: Callable[[int], None] | None) -> None:
    from dask.distributed import as_completed

    futures = client.map(process_bag, jobs, pure=False)
    index = {f.key: i for i, f in enumerate(futures)}
    ac = as_completed(futures)
    last = time.monotonic()
    try:
        while not ac.is_empty():
            batch = ac.next_batch(block=False)
            if not batch:
                if interrupt.wait(POLL_S):
                    interrupt.check()
                continue
            for fut in batch:
                i = index[fut.key]
                done[i] = _result(fut, jobs[i])
                fut.release()
                if progress is not None:
                    progress(1)
            interrupt.check()
            if time.monotonic() - last > FLUSH_S:
                flush()
                last = time.monotonic()
    except BaseException:
        client.cancel([f for f in futures if not f.done()], force=True)
        raise


def _result(fut: Any, job: BagJob) -> BagResult:
    """The task's result; a task that failed outside ``process_bag``'s own catch (its worker
    died, the result did not unpickle) as a failed row of that bag."""
    if fut.status == "finished":
        try:
            return fut.result()
        except Exception as exc:
            err: BaseException = exc
    else:
        err = fut.exception() or RuntimeError(f"task {fut.status}")
    row = {"row": "bag", "bag": job.name, "bag_path": job.path, "vehicle": job.vehicle,
           "date": job.date, "mode": job.mode, "status": "failed",
           "error": f"{type(err).__name__}: {' '.join(str(err).split()) or 'no details'}",
           "software_version": keys.software_version(), "config_hash": job.config_hash,
           "param_hash": keys.param_hash(job.params)}
    return BagResult([row], False, 0.0, 0)


def _tally(s: FleetSummary, done: dict[int, BagResult]) -> None:
    s.results = [done[i] for i in sorted(done)]
    s.ok = s.failed = s.reused = s.events = 0
    s.bag_seconds = s.work_s = s.cpu_s = 0.0
    for r in s.results:
        head = r.rows[0]
        s.ok += head.get("status") == "ok"
        s.failed += head.get("status") != "ok"
        s.reused += r.skipped
        s.events += len(r.rows) - 1
        if not r.skipped:
            s.bag_seconds += float(head.get("duration_s") or 0.0)
            s.work_s += r.work_s
            s.cpu_s += r.cpu_s
