"""A Foxglove WebSocket server beside the live session: a live view with no ROS on the
viewer's side (foxglove-sdk, in a process of its own: live/foxglove_server.py).

Each topic it serves is a channel with its ros2msg schema (rosbags' definitions, as in the
recording) and CDR messages exactly as the node publishes them. The input path pays one
set look-up per message, and a ``deque.append`` while some client subscribes to that topic:
``tap`` only enqueues (bounded, the oldest dropped and counted). A sender thread writes
the queue to the server process's stdin every ``SEND_POLL_S``, one write for all that
waited; a reader thread takes the process's reports (which topics have a subscriber, what
it sent). The server process runs at a lower priority: the SDK's per-message work (3.5 us
under its GIL) and its threads' framing and sending take neither the node's GIL nor, on
a busy machine, its CPU. Its per-client backlog drops a slow client's oldest data
without holding anyone else up. It advertises no capability: client publishing,
parameters and services are refused by the SDK itself (its "does not support" status).
If the server process dies the node goes on; ``report`` says so. No rclpy here: the
node only wires it (``ros/wiring.py``).
"""

from __future__ import annotations

import contextlib
import importlib.util
import json
import queue
import subprocess
import threading
from collections import deque
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

from ..bag.schemas import schema_text
from ..fed_process import spawn, write_all
from .foxglove_server import FRAME

#: messages held for the sender thread: ~1.4 s of everything the node says at 1 kHz
QUEUE = 10_000
#: outgoing messages buffered per client by the SDK, its oldest dropped beyond: ~3 s of
#: everything the node says at 1 kHz, so a viewer whose link or CPU stalls that long loses
#: nothing. In its own process the server no longer waits for the node's GIL and outruns a
#: slow client: at 2048 (0.3 s) a client reading on a loaded machine lost 7 558 of 10 400
#: once. A client that never reads costs at most this many messages of memory (measured:
#: +0.2 MB of the server's RSS for 30 000 it never read; the kernel's socket buffers hold
#: the rest), then nothing.
CLIENT_BACKLOG = 20_000
#: the sender writes what waits this often: the viewer's added delay
SEND_POLL_S = 0.005
#: the pipe to the server process (Linux's default 64 KiB is ~0.1 s of everything at 1 kHz);
#: 1 MiB is the most an unprivileged process may ask for
PIPE_BYTES = 1 << 20
#: the server process's first word (its port, or why not) is awaited this long: its start
#: takes ~0.2 s on a quiet machine
START_S = 60.0
#: the server process is given this long to drain and stop at close, then killed
STOP_S = 10.0


class FoxgloveError(ValueError):
    """The server cannot start (the SDK missing, the port taken, a bad host): one line."""


@dataclass(frozen=True)
class FoxgloveSpec:
    """Where the server listens; 127.0.0.1 unless told otherwise (no authentication)."""

    port: int
    host: str = "127.0.0.1"
    name: str = "driveline_estimator"


class FoxgloveBridge:
    """The server, its channels (``topics``: resolved name -> ROS type) and its sender."""

    def __init__(self, spec: FoxgloveSpec, topics: Iterable[tuple[str, str]]) -> None:
        if importlib.util.find_spec("foxglove") is None:
            raise FoxgloveError("foxglove_port is set but foxglove-sdk is not installed "
                                "(pip install 'powertrain_sim[foxglove]')")
        self.spec = spec
        self.dropped = 0  # messages dropped from the queue (the sender fell behind)
        self.errors = 0  # messages the SDK refused (the server process's count)
        self.sent = 0  # messages the server process handed to the SDK (its count)
        self.failure = ""  # why the server process stopped serving, if it did
        self._topics = list(dict(topics).items())
        self._index = {t: i for i, (t, _) in enumerate(self._topics)}
        self._queue: deque[tuple[str, int, bytes]] = deque(maxlen=QUEUE)
        self._active: frozenset[str] = frozenset()  # topics with a subscriber: replaced whole
        self._stop = threading.Event()
        self._proc = spawn("powertrain_sim.live.foxglove_server")
        assert self._proc.stdin is not None and self._proc.stdout is not None
        first: queue.Queue[dict[str, Any] | None] = queue.Queue()
        self._reader = threading.Thread(target=self._read, args=(first,), name="foxglove-reader",
                                        daemon=True)
        self._reader.start()
        config = {"name": spec.name, "host": spec.host, "port": spec.port, "backlog": CLIENT_BACKLOG,
                  "channels": [(t, typ, schema_text(typ)) for t, typ in self._topics]}
        try:
            self._proc.stdin.write(json.dumps(config).encode() + b"\n")
            self._proc.stdin.flush()
            doc = first.get(timeout=START_S)
        except (OSError, queue.Empty):
            doc = None
        if doc is None or "port" not in doc:
            self._end_process()
            raise FoxgloveError((doc or {}).get("error") or f"the foxglove server process did "
                                f"not start (exit status {self._proc.returncode})")
        self._port = int(doc["port"])
        self._thread = threading.Thread(target=self._send, name="foxglove-sender", daemon=True)
        self._thread.start()

    @property
    def port(self) -> int:
        """The port it listens on (the one chosen when ``spec.port`` was 0)."""
        return self._port

    @property
    def url(self) -> str:
        return f"ws://{self.spec.host}:{self.port}"

    @property
    def topics(self) -> list[str]:
        return [t for t, _ in self._topics]

    def tap(self, topic: str, typ: str, stamp_ns: int, data: bytes) -> None:
        """``LiveSession``'s tap: on the input path, so it only enqueues, and only what some
        client subscribes to."""
        if topic in self._active:
            if len(self._queue) == QUEUE:
                self.dropped += 1  # the append below pushes the oldest out
            self._queue.append((topic, stamp_ns, data))

    def _send(self) -> None:
        """Every ``SEND_POLL_S``, what waits, framed, in one write (the GIL is released while
        the write blocks on a full pipe; the queue then drops its oldest, counted)."""
        fd = self._proc.stdin.fileno()  # type: ignore[union-attr]
        pack, index, q = FRAME.pack, self._index, self._queue
        while True:
            stopping = self._stop.wait(SEND_POLL_S)  # at the stop, what waits still goes
            if not q:
                if stopping:
                    return
                continue
            parts: list[bytes] = []
            for _ in range(len(q)):
                topic, stamp_ns, data = q.popleft()
                parts += (pack(index[topic], stamp_ns, len(data)), data)
            try:
                write_all(fd, b"".join(parts))
            except OSError as exc:  # the server process is gone: the node goes on without it
                self._fail(f"the foxglove server process stopped ({exc.strerror or exc})")
                return
            if stopping:
                return

    def _read(self, first: queue.Queue[dict[str, Any] | None]) -> None:
        """The server process's reports: its first word to ``first``, then the active set
        and the counts."""
        told = False
        for line in self._proc.stdout:  # type: ignore[union-attr]
            try:
                doc = json.loads(line)
            except ValueError:
                continue
            if not told:
                first.put(doc)
                told = True
            elif "active" in doc:
                self._active = frozenset(self._topics[i][0] for i in doc["active"])
                self.sent, self.errors = int(doc["sent"]), int(doc["errors"])
            elif "error" in doc:
                self._fail(str(doc["error"]))
        if not told:
            first.put(None)
        elif not self._stop.is_set():
            self._fail("the foxglove server process exited")

    def _fail(self, why: str) -> None:
        if not self.failure:
            self.failure = why
        self._active = frozenset()

    def report(self) -> dict[str, str]:
        """Its values for /diagnostics."""
        out = {"foxglove": self.url, "foxglove_sent": str(self.sent),
               "foxglove_dropped": str(self.dropped), "foxglove_errors": str(self.errors)}
        if self.failure:
            out["foxglove_failure"] = self.failure
        return out

    def _end_process(self) -> None:
        """Its stdin closed (EOF: it drains, stops the server and exits), then waited for."""
        with contextlib.suppress(OSError):
            self._proc.stdin.close()  # type: ignore[union-attr]
        try:
            self._proc.wait(timeout=STOP_S)
        except subprocess.TimeoutExpired:
            self._proc.kill()
            self._proc.wait()
        self._reader.join()

    def close(self) -> None:
        """Stop and join the sender, then end the server process and join its reader."""
        self._stop.set()
        self._thread.join()
        self._end_process()
