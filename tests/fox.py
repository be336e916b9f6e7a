"""A Foxglove WebSocket client for tests: the ``websockets`` library speaking the protocol
by hand (JSON control messages, binary message data), as the Foxglove app does."""

from __future__ import annotations

import json
import socket
import struct
import time
from contextlib import ExitStack
from typing import Any

from websockets.exceptions import ConnectionClosed
from websockets.sync.client import ClientConnection, connect
from websockets.typing import Subprotocol

#: foxglove-sdk 0.30 answers only ``foxglove.sdk.v1`` (the same protocol as
#: ``foxglove.websocket.v1`` under a new name); the app offers both
SUBPROTOCOLS = [Subprotocol("foxglove.sdk.v1"), Subprotocol("foxglove.websocket.v1")]


def refused(port: int) -> bool:
    """Whether a TCP connection to ``port`` on 127.0.0.1 is refused (nothing listens)."""
    try:
        socket.create_connection(("127.0.0.1", port), timeout=2).close()
    except OSError:
        return True
    return False


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class Client:
    """Connects, reads serverInfo and the advertised channels, subscribes, collects data."""

    def __init__(self, port: int, timeout: float = 30.0, **kwargs: Any) -> None:
        end = time.monotonic() + timeout
        while True:  # the server may still be starting
            try:
                self._stack = ExitStack()
                self.ws: ClientConnection = self._stack.enter_context(connect(
                    f"ws://127.0.0.1:{port}", subprotocols=SUBPROTOCOLS, open_timeout=5, **kwargs))
                break
            except OSError:
                if time.monotonic() > end:
                    raise
                time.sleep(0.2)
        self.info: dict[str, Any] = {}
        self.channels: dict[str, dict[str, Any]] = {}  # topic -> advertised channel
        self.statuses: list[dict[str, Any]] = []
        self.data: dict[int, list[tuple[int, bytes]]] = {}  # subscription -> (log time, payload)
        self._subs: dict[int, str] = {}
        while not (self.info and self.channels):
            self._handle(self.ws.recv(timeout=timeout))

    def _handle(self, msg: str | bytes) -> None:
        if isinstance(msg, bytes):
            if msg[0] == 0x01:  # message data: op, subscription id, log time, payload
                sub, t = struct.unpack_from("<IQ", msg, 1)
                self.data.setdefault(sub, []).append((t, msg[13:]))
            return
        doc = json.loads(msg)
        if doc["op"] == "serverInfo":
            self.info = doc
        elif doc["op"] == "advertise":
            self.channels.update({c["topic"]: c for c in doc["channels"]})
        elif doc["op"] == "status":
            self.statuses.append(doc)

    def send(self, doc: Any) -> None:
        self.ws.send(doc if isinstance(doc, str | bytes) else json.dumps(doc))

    def subscribe(self, *topics: str) -> dict[str, int]:
        """Subscribe to ``topics`` (all when none): topic -> subscription id."""
        ids = {t: 100 + i for i, t in enumerate(topics or list(self.channels))}
        self._subs.update({i: t for t, i in ids.items()})
        self.send({"op": "subscribe", "subscriptions": [{"id": i, "channelId": self.channels[t]["id"]}
                                                        for t, i in ids.items()]})
        return ids

    def received(self, topic: str) -> list[tuple[int, bytes]]:
        return next((v for k, v in self.data.items() if self._subs.get(k) == topic), [])

    def pump(self, seconds: float) -> None:
        """Read what arrives for ``seconds``."""
        end = time.monotonic() + seconds
        while (left := end - time.monotonic()) > 0:
            try:
                self._handle(self.ws.recv(timeout=left))
            except (TimeoutError, ConnectionClosed):
                return

    def pump_until(self, cond: Any, timeout: float) -> bool:
        end = time.monotonic() + timeout
        while not cond():
            if time.monotonic() > end:
                return False
            self.pump(0.05)
        return True

    def close(self) -> None:
        self._stack.close()
