"""The Foxglove WebSocket server's own process (``python -m powertrain_sim.live.foxglove_server``),
started by ``FoxgloveBridge`` (live/foxglove.py) and fed through its stdin.

A process of its own, at a lower CPU priority, so that serving a viewer costs the node's
input path neither the GIL nor the CPU it needs: foxglove-sdk logs each message under the
GIL (3.5 us a message with one client subscribed, measured) and its Rust threads frame
and send them; with everything subscribed that is ~7 000 messages/s at 1 kHz. Nice
``NICE``: on a busy machine the viewer is what waits.

Protocol (all of it between the bridge and this process, nothing else reads it):
- stdin, first line: JSON ``{"name", "host", "port", "backlog", "channels": [[topic, type,
  ros2msg schema text], ...]}``; then frames, each ``FRAME`` (channel index, log time ns,
  payload length) and the CDR payload. EOF: stop the server and exit 0.
- stdout, JSON lines: first ``{"port": N}`` or ``{"error": "one line"}``; then ``{"active":
  [channel indices with a subscriber], "sent": n, "errors": n}`` whenever the active set
  changes and every ``REPORT_S``.
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import signal
import struct
import sys
import threading
from typing import IO, Any

#: channel index (u16), log time (i64 ns), payload length (u32), little-endian
FRAME = struct.Struct("<HqI")
#: the process's niceness (added to the node's): the estimator first, the viewer when a
#: core is free
NICE = 10
#: which channels have a subscriber is looked at this often (a new subscriber's first
#: messages wait at most this long, plus the bridge's SEND_POLL_S)
ACTIVE_POLL_S = 0.1
#: counts are reported at least this often
REPORT_S = 1.0


def _say(out: IO[str], lock: threading.Lock, doc: dict[str, Any]) -> None:
    with lock, contextlib.suppress(OSError):  # a broken pipe: the node is gone, EOF follows
        out.write(json.dumps(doc) + "\n")
        out.flush()


def serve(inp: IO[bytes], out: IO[str]) -> int:
    with contextlib.suppress(OSError):  # a sandbox may refuse it: serve at the node's priority
        os.nice(NICE)
    config = json.loads(inp.readline())
    lock = threading.Lock()
    try:
        import foxglove
    except ImportError:
        _say(out, lock, {"error": "foxglove_port is set but foxglove-sdk is not installed "
                                  "(pip install 'powertrain_sim[foxglove]')"})
        return 2
    # The SDK logs every bad frame through Python's logging: a client sending garbage would
    # make this process print once per frame. Its Rust log filter off; before the start.
    foxglove.set_log_level(logging.CRITICAL)
    context = foxglove.Context()  # nothing else in the process sees these channels
    channels = [foxglove.Channel(topic, schema=foxglove.Schema(name=typ, encoding="ros2msg",
                                                                data=text.encode()),
                                 message_encoding="cdr", context=context)
                for topic, typ, text in config["channels"]]
    try:
        server = foxglove.start_server(name=config["name"], host=config["host"],
                                       port=config["port"], capabilities=[], context=context,
                                       message_backlog_size=config["backlog"])
    except Exception as exc:  # the SDK raises a bare RuntimeError for a bind failure
        _say(out, lock, {"error": f"foxglove server cannot listen on {config['host']}:"
                                  f"{config['port']}: {exc}"})
        return 2
    _say(out, lock, {"port": int(server.port)})
    counts = {"sent": 0, "errors": 0}
    stop = threading.Event()

    def watch() -> None:  # the active set and the counts, to the bridge
        active: list[int] | None = None
        ticks, every = 0, max(1, round(REPORT_S / ACTIVE_POLL_S))
        while not stop.wait(ACTIVE_POLL_S):
            now = [i for i, ch in enumerate(channels) if ch.has_sinks()]
            ticks += 1
            if now != active or ticks % every == 0:
                active = now
                _say(out, lock, {"active": now, **counts})

    watcher = threading.Thread(target=watch, name="foxglove-watch", daemon=True)
    watcher.start()
    try:
        while len(head := inp.read(FRAME.size)) == FRAME.size:
            index, log_time, size = FRAME.unpack(head)
            data = inp.read(size)
            try:
                channels[index].log(data, log_time=log_time)
                counts["sent"] += 1
            except Exception:  # counted and reported: the stream goes on
                counts["errors"] += 1
    finally:
        stop.set()
        watcher.join()
        server.stop()
        _say(out, lock, {"active": [], **counts})
    return 0


def main() -> int:
    # Ctrl-C reaches the whole process group: the node stops first, then closes our stdin
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        return serve(sys.stdin.buffer, sys.stdout)
    except Exception as exc:  # one line for the node (its first word, or its report)
        _say(sys.stdout, threading.Lock(), {"error": f"foxglove server process failed: {exc}"})
        return 2
    finally:  # what a broken pipe left unflushed goes nowhere, not to a line at exit
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())


if __name__ == "__main__":
    sys.exit(main())
