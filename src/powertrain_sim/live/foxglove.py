"""A Foxglove WebSocket server beside the live session: a live view with no ROS on the
viewer's side (foxglove-sdk, whose Rust core speaks the protocol on its own threads).

Each topic it serves is a channel with its ros2msg schema (rosbags' definitions, as in the
recording) and CDR messages exactly as the node publishes them. The input path pays one
set look-up per message, and a ``deque.append`` while some client subscribes to that topic:
``tap`` only enqueues (bounded, the oldest dropped and counted); a sender thread hands the
messages to the server, whose per-client backlog drops a slow client's oldest data without
holding anyone else up. The server advertises no capability: client publishing,
parameters and services are refused by the SDK itself (its "does not support" status).
No rclpy here: the node only wires it (``ros/node.py``).
"""

from __future__ import annotations

import logging
import threading
import time
from collections import deque
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

from ..bag.schemas import schema_text

#: messages held for the sender thread: ~1.4 s of everything the node says at 1 kHz
QUEUE = 10_000
#: outgoing messages buffered per client by the SDK, its oldest dropped beyond (a client
#: that never reads costs this much memory, then nothing)
CLIENT_BACKLOG = 2048
#: the sender looks at the queue this often when it is empty: the viewer's added delay
SEND_POLL_S = 0.005
#: the sender releases the GIL after this many messages (~6 us each): a waiting input
#: callback would otherwise wait for the whole batch, or for Python's 5 ms switch interval
YIELD_EVERY = 8
#: which channels have a subscriber is refreshed this often (a new subscriber's first
#: messages wait at most this long)
ACTIVE_POLL_S = 0.1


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
        try:
            import foxglove
        except ImportError as exc:
            raise FoxgloveError("foxglove_port is set but foxglove-sdk is not installed "
                                "(pip install 'powertrain_sim[foxglove]')") from exc
        # The SDK logs every bad frame, through Python's logging (and the GIL): a client
        # sending garbage would make the node print and hold the GIL once per frame. Its Rust
        # log filter off (it logs nothing at CRITICAL); must precede the server's start.
        foxglove.set_log_level(logging.CRITICAL)
        self.spec = spec
        self.dropped = 0  # messages dropped from the queue (the sender fell behind)
        self.errors = 0  # messages the SDK refused
        self.sent = 0
        self._queue: deque[tuple[Any, int, bytes]] = deque(maxlen=QUEUE)
        self._active: frozenset[str] = frozenset()  # topics with a subscriber: replaced whole
        self._stop = threading.Event()
        # a context of our own: nothing else in the process (an MCAP sink) sees these channels
        self._context = foxglove.Context()
        self._channels: dict[str, Any] = {}
        for topic, typ in topics:
            schema = foxglove.Schema(name=typ, encoding="ros2msg", data=schema_text(typ).encode())
            self._channels[topic] = foxglove.Channel(topic, schema=schema, message_encoding="cdr",
                                                     context=self._context)
        try:
            self.server = foxglove.start_server(
                name=spec.name, host=spec.host, port=spec.port, capabilities=[],
                context=self._context, message_backlog_size=CLIENT_BACKLOG)
        except Exception as exc:  # the SDK raises a bare RuntimeError for a bind failure
            raise FoxgloveError(f"foxglove server cannot listen on {spec.host}:{spec.port}: "
                                f"{exc}") from exc
        self._thread = threading.Thread(target=self._run, name="foxglove-sender", daemon=True)
        self._thread.start()

    @property
    def port(self) -> int:
        """The port it listens on (the one chosen when ``spec.port`` was 0)."""
        return int(self.server.port)

    @property
    def url(self) -> str:
        return f"ws://{self.spec.host}:{self.port}"

    @property
    def topics(self) -> list[str]:
        return list(self._channels)

    def tap(self, topic: str, typ: str, stamp_ns: int, data: bytes) -> None:
        """``LiveSession``'s tap: on the input path, so it only enqueues, and only what some
        client subscribes to."""
        if topic in self._active:
            if len(self._queue) == QUEUE:
                self.dropped += 1  # the append below pushes the oldest out
            self._queue.append((topic, stamp_ns, data))

    def _run(self) -> None:
        next_poll = 0.0
        while not self._stop.is_set():
            now = time.monotonic()
            if now >= next_poll:
                self._active = frozenset(t for t, ch in self._channels.items() if ch.has_sinks())
                next_poll = now + ACTIVE_POLL_S
            if not self._queue:
                self._stop.wait(SEND_POLL_S)
                continue
            for i in range(len(self._queue)):
                topic, stamp_ns, data = self._queue.popleft()
                try:
                    self._channels[topic].log(data, log_time=stamp_ns)
                    self.sent += 1
                except Exception:  # counted in report(): the stream goes on
                    self.errors += 1
                if i % YIELD_EVERY == YIELD_EVERY - 1:
                    time.sleep(0)  # hand the GIL to the input thread if it waits for it

    def report(self) -> dict[str, str]:
        """Its values for /diagnostics."""
        return {"foxglove": self.url, "foxglove_sent": str(self.sent),
                "foxglove_dropped": str(self.dropped), "foxglove_errors": str(self.errors)}

    def close(self) -> None:
        """Stop and join the sender, then stop the server (its threads end with it)."""
        self._stop.set()
        self._thread.join()
        self.server.stop()
