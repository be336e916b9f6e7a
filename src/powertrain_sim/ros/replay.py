"""Replay a bag over DDS with its recorded timing, like ``ros2 bag play``.

Serialized bytes are published as recorded (no decode, no re-encode), scheduled on the
log times against a steady clock, scaled by ``rate``. Reads MCAP and sqlite3 bags through
rosbags. ``clock`` also publishes ``/clock`` (rosgraph_msgs/Clock) with the bag time, for
nodes with use_sim_time.
"""

from __future__ import annotations

import importlib
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import rclpy
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.publisher import Publisher
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from .. import interrupt
from ..bag import BagError, open_bag
from ..bag.reader import bag_qos
from . import runtime


@dataclass(frozen=True)
class ReplayOptions:
    rate: float = 1.0
    clock: bool = False
    loop: bool = False
    start_offset_s: float = 0.0
    topics: tuple[str, ...] = ()
    remap: tuple[tuple[str, str], ...] = ()
    wait_for_subscribers_s: float = 0.0
    reliable: bool = False


def message_class(type_name: str) -> type:
    pkg, _, name = type_name.split("/")
    try:
        return getattr(importlib.import_module(f"{pkg}.msg"), name)
    except (ImportError, AttributeError):
        raise BagError(f"message type {type_name} is not installed") from None


#: History of a reliable publisher, at least (samples): a reliable KEEP_LAST writer drops
#: its oldest unacknowledged sample when its history is full, so the recorded depth (often
#: 10) lost samples whenever a subscriber fell 10 ms behind a 1 kHz replay (3 of 4001 under
#: load in a test). The depth is not part of QoS matching: subscribers see no difference.
RELIABLE_DEPTH = 2000


def _qos(profiles: list[dict] | None, reliable: bool = False) -> QoSProfile:
    """The recorded QoS; ``reliable`` publishes a best-effort topic reliable: a best-effort
    subscriber still matches it, and a reliable one gets every sample, including those sent
    before it had matched the writer (best effort loses them: discovery is two-sided)."""
    p = (profiles or [{}])[0]
    qos = QoSProfile(depth=max(int(p.get("depth", 10) or 10), RELIABLE_DEPTH))
    if p.get("reliability") == "best_effort" and not reliable:
        qos.reliability = ReliabilityPolicy.BEST_EFFORT
        qos.depth = int(p.get("depth", 10) or 10)
    if p.get("durability") == "transient_local":
        qos.durability = DurabilityPolicy.TRANSIENT_LOCAL
    return qos


#: After the last message the publishers stay this long (s): a best-effort sample still in
#: flight is lost when its writer goes away (the demo's last sample often was), and
#: reliable ones get this long to be acknowledged.
LINGER_S = 1.0


def _linger(pubs: Sequence[Publisher]) -> None:
    end = time.monotonic() + LINGER_S
    for pub in pubs:
        if pub.qos_profile.reliability == ReliabilityPolicy.RELIABLE:
            left = max(0.0, end - time.monotonic())
            pub.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9)))
    interrupt.wait(max(0.0, end - time.monotonic()))


def parse_remap(items: Sequence[str]) -> tuple[tuple[str, str], ...]:
    out = []
    for item in items:
        old, sep, new = item.partition(":=")
        if not sep or not old or not new:
            raise ValueError(f"--remap takes OLD:=NEW, got {item!r}")
        out.append((old, new))
    return tuple(out)


def replay(node: Node, bag: str | Path, opts: ReplayOptions) -> int:
    """Publish the bag's messages; returns how many were published."""
    if not opts.rate > 0:
        raise ValueError(f"--rate must be > 0, got {opts.rate}")
    bag = Path(bag)
    remap = dict(opts.remap)
    count = 0
    with open_bag(bag) as reader:
        conns = [c for c in reader.connections if not opts.topics or c.topic in opts.topics]
        if not conns:
            raise BagError(f"{bag}: none of the topics {list(opts.topics)} is in the bag")
        pubs = {}
        for c in conns:
            if c.topic not in pubs:
                pubs[c.topic] = node.create_publisher(message_class(c.msgtype),
                                                      remap.get(c.topic, c.topic),
                                                      _qos(bag_qos(bag, c.topic), opts.reliable))
        clock_pub = None
        if opts.clock:
            from rosgraph_msgs.msg import Clock

            clock_pub = node.create_publisher(Clock, "/clock", 10)
        deadline = time.monotonic() + opts.wait_for_subscribers_s
        waited = False
        watched = [*pubs.values(), *([clock_pub] if clock_pub is not None else [])]
        while (time.monotonic() < deadline and not interrupt.requested()
               and not all(p.get_subscription_count() for p in watched)):
            waited = True
            time.sleep(0.05)
        if waited:
            interrupt.wait(0.5)  # discovery is two-sided: let the subscriber match us too
        start_ns = reader.start_time + int(opts.start_offset_s * 1e9)
        while True:
            t_wall0 = time.monotonic()
            for conn, log_ns, data in reader.messages(connections=conns, start=start_ns):
                target = t_wall0 + (log_ns - start_ns) * 1e-9 / opts.rate
                delay = target - time.monotonic()
                if (delay > 0 and interrupt.wait(delay)) or interrupt.requested():
                    return count  # SIGINT/SIGTERM: stop between two messages
                if clock_pub is not None:
                    from rosgraph_msgs.msg import Clock

                    msg = Clock()
                    msg.clock.sec, msg.clock.nanosec = divmod(int(log_ns), 1_000_000_000)
                    clock_pub.publish(msg)
                pubs[conn.topic].publish(bytes(data))
                count += 1
            if not opts.loop:
                _linger(watched)
                return count


def main(bag: str | Path, opts: ReplayOptions, ros_args: Sequence[str] = ()) -> int:
    """``powertrain-sim replay``: a node of its own, the bag replayed, everything destroyed
    after the loop has stopped (SIGINT/SIGTERM end it between two messages)."""
    runtime.init(["powertrain-sim", *ros_args])
    node = rclpy.create_node("powertrain_replay")
    try:
        return replay(node, bag, opts)
    finally:
        node.destroy_node()
        runtime.shutdown()
