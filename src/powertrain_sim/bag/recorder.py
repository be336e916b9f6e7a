"""A bag recorded by a process of its own (bag/recorder_process.py), as rosbag2's recorder
is one: the live session's recording.

The caller's thread only gathers (``add``, ~3 us a sample of seven messages) and, at a
moment it chooses (``settle``, right after its publish), frames what waits and writes it
to the process's stdin without blocking: the MCAP work, chunk closes and metadata.yaml
run on the other core, under another GIL. What the pipe cannot take at once waits in
memory (up to ``BACKLOG_BYTES``, then messages are dropped and counted as the writer
counts what a full disk refuses); ``flush`` and ``close`` deliver everything. A reader
thread takes the process's reports: bytes and files written, messages dropped, the
first write error. If the process dies, the error says so and the caller goes on.

Life cycle: ``Recorder(path, topics, ...)`` takes the idle process (the one ``prestart``
started, or the last ``Recorder``'s: a process's start, ~0.2 s, then lies outside the
caller's activation) or starts one, and waits for the bag to be created (a ``BagError``
with the writer's own line if it cannot be); ``add``/``settle``/``flush`` on one thread;
``close`` finalises the bag and leaves the process idle for the next; ``discard_spare``
ends the idle one. The EOF of its stdin finalises an open bag and ends the process, so a
caller that dies also leaves a finalised bag.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import os
import subprocess
import threading
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..fed_process import spawn, write_all
from .errors import BagError
from .recorder_process import CLOSE, CUSTOM, HEAD, MESSAGES, OPEN
from .writer import Topic

__all__ = ["Recorder"]

#: framed messages held in memory while the process cannot keep up (~90 s at 1 kHz)
BACKLOG_BYTES = 64 << 20
#: the bag's creation (the process's first word) is awaited this long: a process's start
#: takes ~0.2 s on a quiet machine (importing numpy and the writer)
START_S = 60.0
#: at close, the process is given this long to write what it holds and finalise
STOP_S = 60.0


_spare: subprocess.Popen[bytes] | None = None
_spare_lock = threading.Lock()


def _spawn() -> subprocess.Popen[bytes]:
    return spawn("powertrain_sim.bag.recorder_process")


def prestart() -> None:
    """Start the next ``Recorder``'s process now (it imports while the caller does other
    things); nothing if one waits already."""
    global _spare
    with _spare_lock:
        if _spare is None or _spare.poll() is not None:
            _spare = _spawn()


def _pop_spare() -> subprocess.Popen[bytes] | None:
    global _spare
    with _spare_lock:
        proc, _spare = _spare, None
    return proc


def discard_spare() -> None:
    """End the idle process, if there is one (its stdin's EOF ends it)."""
    if (proc := _pop_spare()) is not None:
        _end(proc, kill=False)


def _take() -> subprocess.Popen[bytes]:
    proc = _pop_spare()
    return proc if proc is not None and proc.poll() is None else _spawn()


class Recorder:
    """``BagWriter``'s arguments; ``WriteBatch``'s ``add`` and ``flush``, ``settle``, and
    the writer's ``dir``, ``custom_data``, ``bytes_written``, ``dropped``, ``error`` and
    ``close``, ``file_count`` (see module)."""

    def __init__(self, path: str | Path, topics: Sequence[Topic],
                 custom_data: Mapping[str, str] | None = None, compression: str = "",
                 chunk_period_s: float = 0.5, max_file_bytes: int = 0,
                 max_file_duration_s: float = 0.0, max_messages: int = 512) -> None:
        self.dir = Path(path)
        self.custom_data = dict(custom_data or {})
        self.max_messages = max_messages
        self.backlog_bytes = BACKLOG_BYTES
        self.bytes_written = 0
        self._writer_dropped = 0  # the process's count (a write error)
        self.error: str | None = None
        self._files = 0
        self._lost = 0  # dropped on this side (backlog full, process gone)
        self._framed = self._received = 0  # messages sent, and those the process took
        self._index = {t.name: i for i, t in enumerate(topics)}
        self._topics: list[int] = []
        self._log_ns: list[int] = []
        self._data: list[bytes] = []
        self._out = bytearray()  # framed, not yet taken by the pipe
        self._closed = False
        self._proc = _take()
        assert self._proc.stdin is not None and self._proc.stdout is not None
        self._fd = self._proc.stdin.fileno()
        self._first = threading.Event()
        self._word: dict[str, Any] = {}
        self._reader = threading.Thread(target=self._read, name="recorder-reader", daemon=True)
        self._reader.start()
        config = {"path": str(self.dir), "custom_data": self.custom_data,
                  "topics": [(t.name, t.type, dataclasses.asdict(t.qos)) for t in topics],
                  "chunk_period_s": chunk_period_s, "compression": compression,
                  "max_file_bytes": max_file_bytes, "max_file_duration_s": max_file_duration_s}
        body = json.dumps(config).encode()
        with contextlib.suppress(OSError):  # the process is gone: its word (or exit) says why
            write_all(self._fd, HEAD.pack(OPEN, 0, len(body)) + body)
        if not self._first.wait(START_S) or "ok" not in self._word:
            self._reader.join(timeout=1.0)
            if "error" in self._word and self._proc.poll() is None:
                _give_back(self._proc)  # it refused this bag, and waits for the next
            else:
                _end(self._proc, kill=True)
            raise BagError(self._word.get("error") or f"{self.dir}: the recording process did not "
                           f"start (exit status {self._proc.returncode})")
        os.set_blocking(self._fd, False)

    @property
    def dropped(self) -> int:
        """Messages not written: the process's count and this side's (backlog full,
        process gone)."""
        return self._writer_dropped + self._lost

    @property
    def file_count(self) -> int:
        """Files of the bag finished so far (split)."""
        return self._files

    # --- the caller's thread ------------------------------------------------------------
    def add(self, topics: Sequence[str], log_times_ns: Sequence[int] | np.ndarray,
            data: Sequence[bytes]) -> None:
        """Messages in order: one (declared) topic name per message."""
        self._topics.extend(self.ids(topics))
        self._log_ns.extend(np.asarray(log_times_ns, dtype=np.int64).tolist())
        self._data.extend(data)

    def ids(self, topics: Sequence[str]) -> list[int]:
        """The (declared) topics' numbers, for ``add_at``."""
        try:
            return [self._index[t] for t in topics]
        except KeyError as exc:
            raise BagError(f"topic {exc.args[0]} was not declared for this bag") from None

    def add_at(self, ids: list[int], log_time_ns: int, data: Sequence[bytes]) -> None:
        """Messages of one log time, one per topic number of ``ids`` (the node's outputs of
        a sample: no look-up or array per message)."""
        self._topics.extend(ids)
        self._log_ns.extend([log_time_ns] * len(ids))
        self._data.extend(data)

    def settle(self) -> None:
        """Send what was gathered once ``max_messages`` wait (never blocks)."""
        if len(self._data) >= self.max_messages or self._out:
            self._frame()
            self._push()

    def flush(self) -> None:
        """Send everything gathered now (never blocks: what the pipe refuses follows at the
        next call)."""
        self._frame()
        self._push()

    def close(self) -> None:
        """Deliver everything, then let the process finalise the bag; waits for it. The
        process then waits for the next ``Recorder``."""
        if self._closed:
            return
        self._closed = True
        self._frame()
        body = json.dumps(self.custom_data).encode()
        self._out += HEAD.pack(CUSTOM, 0, len(body)) + body + HEAD.pack(CLOSE, 0, 0)
        if self._proc.poll() is None:
            os.set_blocking(self._fd, True)
            try:
                write_all(self._fd, bytes(self._out))
            except OSError:
                self._gone()
            self._out.clear()
        self._reader.join(timeout=STOP_S)  # it ends at the "closed" report
        if self._reader.is_alive() or self.error is not None or self._proc.poll() is not None:
            _end(self._proc, kill=self._reader.is_alive())
            self._reader.join()
        else:
            _give_back(self._proc)

    # --- helpers ------------------------------------------------------------------------
    def _frame(self) -> None:
        n = len(self._data)
        if n == 0:
            return
        topics, log_ns, data = self._topics, self._log_ns, self._data
        self._topics, self._log_ns, self._data = [], [], []
        if self.error is not None:  # the writer stopped, or the process is gone
            self._lose(n)
            return
        body = b"".join(data)
        if len(self._out) + len(body) > self.backlog_bytes:
            self._lose(n)  # the process cannot keep up: counted, as a full disk's are
            return
        self._framed += n
        self._out += HEAD.pack(MESSAGES, n, 14 * n + len(body))
        self._out += np.array(topics, dtype="<u2").tobytes()
        self._out += np.array(log_ns, dtype="<i8").tobytes()
        self._out += np.fromiter(map(len, data), dtype="<u4", count=n).tobytes()
        self._out += body

    def _push(self) -> None:
        """As much of the backlog as the pipe takes now."""
        if not self._out:
            return
        try:
            sent = os.write(self._fd, self._out)
        except BlockingIOError:
            return
        except OSError:
            self._gone()
            return
        del self._out[:sent]

    def _lose(self, n: int) -> None:
        self._lost += n

    def _gone(self) -> None:
        """The process stopped taking messages: what it did not report received is lost,
        and said so."""
        self._out.clear()
        self._lose(self._framed - self._received)
        self._framed = self._received
        if self.error is None:
            self.error = f"{self.dir}: the recording process stopped (exit status {self._proc.poll()})"

    def _read(self) -> None:
        """The process's first word, then its reports until the bag is closed."""
        for line in self._proc.stdout:  # type: ignore[union-attr]
            try:
                doc = json.loads(line)
            except ValueError:
                continue
            if not self._first.is_set():
                self._word = doc
                self._first.set()
                if "ok" not in doc:
                    return  # it refused the bag: no reports follow
                continue
            if "bytes" in doc:
                self.bytes_written, self._files = int(doc["bytes"]), int(doc["files"])
                self._received = int(doc["received"])
                self._writer_dropped = int(doc["dropped"])
                if doc["error"] and self.error is None:
                    self.error = str(doc["error"])
            if doc.get("closed"):
                return
        self._first.set()
        if self.error is None:  # its stdout ended before the bag was closed
            self.error = f"{self.dir}: the recording process stopped (exit status {self._proc.wait()})"


def _give_back(proc: subprocess.Popen[bytes]) -> None:
    """A healthy process, idle between bags: the next ``Recorder``'s, or ended."""
    global _spare
    with _spare_lock:
        if _spare is None:
            _spare, proc = proc, None  # type: ignore[assignment]
    if proc is not None:
        _end(proc, kill=False)


def _end(proc: subprocess.Popen[bytes], kill: bool) -> None:
    """Its stdin closed (the EOF finalises an open bag and ends it), then waited for."""
    with contextlib.suppress(OSError):
        proc.stdin.close()  # type: ignore[union-attr]
    try:
        proc.wait(timeout=1.0 if kill else STOP_S)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
    with contextlib.suppress(OSError):
        proc.stdout.close()  # type: ignore[union-attr]
