"""The live recording's own process (``python -m powertrain_sim.bag.recorder_process``):
a ``BagWriter`` fed through stdin by ``Recorder`` (bag/recorder.py).

Why a process: the writer's work (a ``write_many`` of 512 messages ~1 ms, a chunk's close
~0.4 ms every 0.1 s, metadata.yaml ~2-4 ms every 2 s, measured) ran on the node's input
thread and delayed the samples behind it; on a thread of its own it took the GIL from
them instead (docs/performance.md). Here it takes neither, and runs at a lower CPU
priority (``NICE``): on a busy machine the recording waits, not the estimate. It lives
exactly as long as its stdin: EOF (the node closed it, or died) finalises the bag and
exits, so even a SIGKILLed node leaves a finalised bag with all it had sent.

One process records one bag after another (the managed node's activations): between
two it waits, imported, for the next.

Protocol (between ``Recorder`` and this process only): stdin carries frames, each
``HEAD`` (kind, count, payload length) and its payload:
- ``OPEN``: JSON ``{"path", "topics": [[name, type, qos mapping], ...], "custom_data",
  "chunk_period_s", "compression", "max_file_bytes", "max_file_duration_s"}``;
- ``MESSAGES``: ``count`` topic indices (u16), log times (i64 ns), payload lengths (u32),
  then the payloads end to end;
- ``CUSTOM``: JSON mapping added to the bag's custom_data (sent before the close);
- ``CLOSE``: finalise the bag, then wait for the next ``OPEN``; the EOF finalises it too,
  and ends the process.
stdout, JSON lines, for each ``OPEN``: ``{"ok": true}`` or ``{"error": "one line"}``;
then ``{"bytes", "files", "received", "dropped", "error"}`` (messages taken, messages
the writer dropped, its first error) at most every ``REPORT_S`` while it writes, and
once more with ``"closed": true`` when the bag is finalised.
"""

from __future__ import annotations

import contextlib
import json
import os
import select
import signal
import struct
import sys
import time
from typing import IO, Any

import numpy as np

#: frame head: kind (u32), message count (u32), payload length (u64), little-endian
HEAD = struct.Struct("<IIQ")
OPEN, MESSAGES, CUSTOM, CLOSE = 1, 2, 3, 4
#: the process's niceness (added to the node's)
NICE = 5
#: counts are reported at least this often while messages come
REPORT_S = 0.1


class _Frames:
    """Frames from a file descriptor; ``next(timeout)`` -> (kind, count, payload), None on
    a timeout, EOFError at the end."""

    def __init__(self, fd: int) -> None:
        self.fd = fd
        self.buf = bytearray()

    def _fill(self, need: int, timeout: float | None) -> bool:
        while len(self.buf) < need:
            if timeout is not None and not self.buf:
                ready, _, _ = select.select([self.fd], [], [], timeout)
                if not ready:
                    return False
            chunk = os.read(self.fd, 1 << 20)
            if not chunk:
                raise EOFError
            self.buf += chunk
        return True

    def next(self, timeout: float | None = None) -> tuple[int, int, bytes] | None:
        if not self._fill(HEAD.size, timeout):
            return None
        kind, count, size = HEAD.unpack_from(self.buf)
        self._fill(HEAD.size + size, None)  # a frame is written whole: the rest follows
        payload = bytes(self.buf[HEAD.size:HEAD.size + size])
        del self.buf[:HEAD.size + size]
        return kind, count, payload


def _say(out: IO[str], doc: dict[str, Any]) -> None:
    with contextlib.suppress(OSError):  # a broken pipe: the node is gone, EOF follows
        out.write(json.dumps(doc) + "\n")
        out.flush()


def _open_imports() -> None:
    """What a bag's opening imports, before the first OPEN comes (a prestarted process is
    then ready when it does)."""
    from . import writer  # noqa: F401


def _open(config: dict[str, Any]) -> Any:
    from .metadata import Qos
    from .writer import BagWriter, Topic

    topics = [Topic(name, typ, Qos(**qos)) for name, typ, qos in config["topics"]]
    return BagWriter(config["path"], topics, custom_data=config["custom_data"],
                     chunk_period_s=config["chunk_period_s"], compression=config["compression"],
                     max_file_bytes=config["max_file_bytes"],
                     max_file_duration_s=config["max_file_duration_s"])


def _messages(count: int, payload: bytes) -> tuple[np.ndarray, np.ndarray, list[bytes]]:
    ids = np.frombuffer(payload, "<u2", count, 0)
    logs = np.frombuffer(payload, "<i8", count, 2 * count)
    lens = np.frombuffer(payload, "<u4", count, 10 * count)
    ends = (14 * count + np.cumsum(lens, dtype=np.int64)).tolist()
    starts = [14 * count, *ends[:-1]]
    return ids, logs, [payload[a:b] for a, b in zip(starts, ends, strict=True)]


def serve(frames: _Frames, out: IO[str]) -> int:
    """Bags one after another, until the EOF."""
    from .errors import BagError

    with contextlib.suppress(OSError):  # a sandbox may refuse it: write at the node's priority
        os.nice(NICE)
    _open_imports()
    while True:
        try:
            first = frames.next()
        except EOFError:
            return 0
        if first is None or first[0] != OPEN:
            _say(out, {"error": "the recording process got a frame before a bag to open"})
            return 2
        config = json.loads(first[2])
        try:
            writer = _open(config)
        except (BagError, OSError, ValueError) as exc:
            _say(out, {"error": str(exc)})  # the next OPEN may do better
            continue
        _say(out, {"ok": True})
        if not record(writer, [name for name, _, _ in config["topics"]], frames, out):
            return 0


def record(writer: Any, names: list[str], frames: _Frames, out: IO[str]) -> bool:
    """One bag's frames until ``CLOSE`` (True: more may follow) or the EOF (False)."""
    received = 0
    said: dict[str, Any] = {}
    said_at = 0.0

    def report(force: bool = False, **extra: Any) -> None:
        nonlocal said, said_at
        now = time.monotonic()
        doc = {"bytes": writer.bytes_written, "files": len(writer.files), "received": received,
               "dropped": writer.dropped, "error": writer.error, **extra}
        # an error at once; news every REPORT_S; nothing while nothing changes
        if force or doc["error"] != said.get("error") or (doc != said and now - said_at >= REPORT_S):
            _say(out, doc)
            said, said_at = doc, now

    more = False
    try:
        while True:
            try:
                frame = frames.next(timeout=writer.chunk_period_s)
            except EOFError:
                break
            if frame is None:  # nothing came for a chunk's period: close what is open
                writer.tick()
            elif frame[0] == MESSAGES:
                ids, logs, data = _messages(frame[1], frame[2])
                writer.write_many([names[i] for i in ids.tolist()], logs, data)
                received += frame[1]
            elif frame[0] == CUSTOM:
                writer.custom_data.update(json.loads(frame[2]))
            elif frame[0] == CLOSE:
                more = True
                break
            report()
    finally:
        writer.close()
        report(force=True, closed=True)
    return more


def main() -> int:
    # Ctrl-C and a group's SIGTERM reach this process too: the node stops first, then closes
    # our stdin (or dies, which closes it too); the bag is finalised at that EOF
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    try:
        return serve(_Frames(sys.stdin.fileno()), sys.stdout)
    except Exception as exc:  # one line for the node (its first word, or its report)
        _say(sys.stdout, {"error": f"the recording process failed: {exc}"})
        return 2
    finally:  # what a broken pipe left unflushed goes nowhere, not to a line at exit
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())


if __name__ == "__main__":
    # every bag is closed and every line said: no interpreter teardown (~60 ms of the
    # caller's cleanup, which waits for this exit)
    os._exit(main())
