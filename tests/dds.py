"""Isolation for tests over real DDS: a ROS domain of their own, held while they run.

Each DDS test takes a domain ID nobody on this machine holds (a lock file per ID, so that
parallel pytest runs do not meet either) and that none used in the last LINGER_S seconds:
a crashed node's participant lingers until its lease expires, and a test that met it
would take it for its own node. Spawned processes get the ID through ROS_DOMAIN_ID.
"""

from __future__ import annotations

import fcntl
import os
import random
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

LOCKS = Path("/tmp/powertrain_sim_dds")
#: domain IDs usable on Linux with Fast DDS's default port mapping
DOMAINS = range(1, 233)
#: a domain used more recently than this is left alone (Fast DDS's lease is 20 s)
LINGER_S = 30.0
#: how long a spawned node may take to say "ready" (imports, kernels loaded from the cache).
#: A bound against a hang, not a speed check: at nice 15 beside busy processes on 2 cores
#: (load 7) a node that needed 2 s of CPU said it after 91 s
READY_S = 300.0


@contextmanager
def domain() -> Iterator[int]:
    """A free ROS domain ID, locked for the duration."""
    LOCKS.mkdir(exist_ok=True)
    ids = list(DOMAINS)
    random.shuffle(ids)
    for d in ids:
        path = LOCKS / f"{d}.lock"
        fh = path.open("a+")
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            fh.close()
            continue
        if time.time() - path.stat().st_mtime < LINGER_S and path.stat().st_size:
            fcntl.flock(fh, fcntl.LOCK_UN)
            fh.close()
            continue
        try:
            yield d
        finally:
            fh.seek(0)
            fh.truncate()
            fh.write(f"{os.getpid()} {time.time()}\n")  # size > 0 and mtime: recently used
            fh.flush()
            fcntl.flock(fh, fcntl.LOCK_UN)
            fh.close()
        return
    raise RuntimeError("no free ROS domain ID")


@dataclass
class Dds:
    """A test's own rclpy context, node and executor on its own domain."""

    domain_id: int
    context: Any
    node: Any
    executor: Any
    spawned: list[subprocess.Popen] = field(default_factory=list)

    @property
    def env(self) -> dict[str, str]:
        # PYTHONFAULTHANDLER: a process that hangs is sent SIGABRT (wait_for_line) and
        # prints every thread's stack before it dies
        return {**os.environ, "PYTHONFAULTHANDLER": "1", "ROS_DOMAIN_ID": str(self.domain_id),
                "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}

    def spawn(self, *args: str, **env: str) -> subprocess.Popen:
        """``python -m powertrain_sim ARGS`` on this domain (and ``env``), output captured;
        killed when the session ends if the test left it running (a test that failed before
        its own stop), so that no node outlives its domain's lock."""
        proc = subprocess.Popen([sys.executable, "-m", "powertrain_sim", *args],
                                stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                                env={**self.env, **env})
        self.spawned.append(proc)
        return proc

    def run(self, *args: str, timeout: float = 180) -> subprocess.CompletedProcess:
        return subprocess.run([sys.executable, "-m", "powertrain_sim", *args],
                              capture_output=True, text=True, timeout=timeout, env=self.env)

    def spin_until(self, cond: Callable[[], bool], timeout: float) -> bool:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.05)
            if cond():
                return True
        return False

    def spin_for(self, seconds: float) -> None:
        self.spin_until(lambda: False, seconds)

    def call(self, client: Any, request: Any, timeout: float = 120, resend_s: float = 5.0) -> Any:
        """The reply to an idempotent service request, sent again while none comes.

        Why again: the server sends its reply only to a client whose response reader it has
        matched; rmw_fastrtps waits 100 ms for that match and then drops the reply
        ("client will not receive response", a RuntimeWarning in the server). Discovery
        is not symmetric, so ``wait_for_service`` (the client's view) can be true while
        the server has not matched the client yet: under load the first calls of a new
        client lose their replies. Only for requests that may be served twice."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            fut = client.call_async(request)
            if self.spin_until(fut.done, min(resend_s, max(0.0, end - time.monotonic()))):
                return fut.result()
            client.remove_pending_request(fut)
        raise AssertionError(f"no reply from {client.srv_name} within {timeout} s")


@contextmanager
def session(name: str = "powertrain_test") -> Iterator[Dds]:
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    with domain() as d:
        ctx = rclpy.Context()
        rclpy.init(context=ctx, domain_id=d, signal_handler_options=SignalHandlerOptions.NO)
        node = rclpy.create_node(name, context=ctx)
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        dds = Dds(d, ctx, node, ex)
        try:
            yield dds
        finally:
            for proc in dds.spawned:
                if proc.poll() is None:
                    proc.kill()
                    proc.communicate(timeout=60)
            ex.shutdown()
            node.destroy_node()
            ctx.shutdown()


def stop(proc: subprocess.Popen, sig: int = signal.SIGINT, timeout: float = 60) -> str:
    """Signal a spawned process and return its output once it has exited."""
    proc.send_signal(sig)
    out, _ = proc.communicate(timeout=timeout)
    return out


def wait_for_line(proc: subprocess.Popen, text: str, timeout: float) -> list[str]:
    """Read the process's output up to a line containing ``text``; the lines read.

    One blocking ``readline`` at a time, each on a thread of its own so that the wait has a
    timeout: a select() on the pipe beside the buffered text stream missed a line that
    came in one read with the line before it (both then sat in the stream's buffer, and the
    pipe stayed silent), which made a node that had logged 'ready' look hung."""
    import queue
    import threading

    assert proc.stdout is not None
    stream = proc.stdout
    lines: list[str] = []

    pending: list[queue.Queue[str]] = []  # the read under way, if one timed out

    def next_line(wait: float) -> str | None:
        """The next line ('' at the end), or None if none came within ``wait`` (the read
        goes on, and the next call waits for it)."""
        if not pending:
            box: queue.Queue[str] = queue.Queue(maxsize=1)
            threading.Thread(target=lambda: box.put(stream.readline()), daemon=True).start()
            pending.append(box)
        try:
            line = pending[0].get(timeout=max(wait, 0.0))
        except queue.Empty:
            return None
        pending.clear()
        return line

    end = time.monotonic() + timeout
    while (line := next_line(end - time.monotonic())):
        lines.append(line)
        if text in line:
            return lines
    status = proc.poll()
    hung = line is None and status is None
    if hung:  # its threads' stacks name where (faulthandler, Dds.env)
        proc.send_signal(signal.SIGABRT)
        end = time.monotonic() + 10.0
        while (line := next_line(end - time.monotonic())):
            lines.append(line)
    said = "; it hung: sent SIGABRT, its stacks follow" if hung else ""
    raise AssertionError(f"{text!r} not seen (exit {status}{said}):\n" + "".join(lines))
