"""A subscription served straight from its own wait set, beside rclpy's executor.

Why: rclpy's (Jazzy) executor rebuilds its wait set in Python and wraps every callback in a
task for each message it dispatches. Measured here at 1 kHz (``bench node --baseline``),
a relay that does nothing else spends 54-61 % of a core that way, 19-23 % served like this.
On a 2-core machine the CPU saved is latency saved: every process that handles the stream
competes for the same cores.

How: the subscription is created in a callback group whose entities rclpy's executor never
runs; ``spin`` waits on the subscription, a guard condition that ``stop`` triggers and,
every ``POLL_S``, its QoS-event handlers (message lost, incompatible type), and calls their
callbacks on the calling thread. The event handlers must be served here too: rmw_fastrtps
wakes a wait set that holds a subscription's events at every message the subscription
receives, so in the executor's they would cost as much as the messages did. The executor,
on another thread, keeps serving the node's timers and services: callbacks of both threads
must share a lock. This is what ``rclpy.wait_for_message`` does for one message, kept open.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from typing import Any, cast

from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.event_handler import EventHandler
from rclpy.executors import SingleThreadedExecutor
from rclpy.guard_condition import GuardCondition
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node

from .. import interrupt

RCLError = _rclpy.RCLError
# how often each wait returns to look at the stop request and the signal flag (s): the
# longest a SIGINT/SIGTERM waits before the node winds down
POLL_S = 0.1


class ServedHere(ReentrantCallbackGroup):
    """A callback group that rclpy's executor leaves alone: ``spin`` serves its entities (or
    their owner takes their messages itself, as the observer's hub input does)."""

    def can_execute(self, entity: Any) -> bool:
        return False

    def beginning_execution(self, entity: Any) -> bool:
        return False


class DirectSubscription:
    """``node.create_subscription(..., raw=True)`` whose messages ``spin`` delivers.

    Life cycle: create, ``spin`` (on one thread), ``stop`` (from any thread) or a signal,
    then ``destroy`` on the spinning thread once ``spin`` has returned: nothing is destroyed
    while a wait uses it (rclpy 7.1.6 crashes natively when that happens).
    """

    def __init__(self, node: Node, msg_type: type, topic: str, callback: Callable[[bytes], None],
                 qos: Any, on_batch: Callable[[list[bytes]], None] | None = None,
                 **kwargs: Any) -> None:
        self.sub = node.create_subscription(msg_type, topic, callback, qos, raw=True,
                                            callback_group=ServedHere(), **kwargs)
        self.callback = callback
        # with ``on_batch``, each wake-up's messages in one call instead (one take fewer
        # per wake-up than a callback that takes the rest itself, and one Python call)
        self.on_batch = on_batch
        self._context = node.context
        # ``stop`` ends a wait at once
        self._wake: GuardCondition | None = GuardCondition(None, None, node.context)
        self._stop = threading.Event()
        self._beside: list[EventHandler] = []

    def serve_events_of(self, sub: Any) -> None:
        """Serve the QoS events of ``sub`` too, a subscription in ``ServedHere`` whose
        messages its owner takes (before ``spin``)."""
        self._beside += list(cast("list[EventHandler]", sub.event_handlers))

    @property
    def topic_name(self) -> str:
        return self.sub.topic_name

    def take(self) -> bytes | None:
        """The next queued message without waiting, else None."""
        with self.sub.handle:
            taken = self.sub.handle.take_message(self.sub.msg_type, True)
        return None if taken is None else taken[0]

    def running(self) -> bool:
        return self._context.ok() and not self._stop.is_set() and not interrupt.requested()

    def spin(self) -> None:
        """Deliver messages until ``stop``, a SIGINT/SIGTERM (``interrupt``) or the context's
        shutdown."""
        # rclpy 7 annotates Subscription.event_handlers as one EventHandler; it is the list
        # that QoSSubscriptionEventHandlers.create_event_handlers returns
        events = [*cast("list[EventHandler]", self.sub.event_handlers), *self._beside]
        ws = _rclpy.WaitSet(1, 1, 0, 0, 0, len(events), self._context.handle)
        handle = self.sub.handle
        wake = self._wake
        assert wake is not None, "spin after destroy"
        timeout_ns = int(POLL_S * 1e9)
        events_due = 0.0
        while self.running():
            ws.clear_entities()
            ws.add_subscription(handle)
            ws.add_guard_condition(wake.handle)
            # The QoS events are looked at every POLL_S, not at every message: each one in
            # the wait set costs the wait ~5-7 us of CPU (measured); a lost-message count
            # or an incompatible publisher waits at most POLL_S to be counted
            now = time.monotonic()
            watch = events if now >= events_due else ()
            if watch:
                events_due = now + POLL_S
            for ev in watch:
                ev.add_to_wait_set(ws)
            ws.wait(timeout_ns)  # releases the GIL; Python's signal handler runs after it
            if self.on_batch is not None:
                batch = []
                while (raw := self.take()) is not None:
                    batch.append(raw)
                if batch:
                    self.on_batch(batch)
            else:
                while (raw := self.take()) is not None:
                    self.callback(raw)
            for ev in watch:
                if ev.is_ready(ws) and (status := ev.take_data()) is not None:
                    ev.callback(status)

    def stop(self) -> None:
        self._stop.set()
        if self._wake is not None:
            self._wake.trigger()

    def destroy(self) -> None:
        """Destroy the wake-up guard condition (once; the subscription stays the node's)."""
        if self._wake is not None:
            self._wake.destroy()
            self._wake = None


def spin_beside(node: Node, direct: DirectSubscription) -> None:
    """``direct.spin()`` on this thread, rclpy's executor for the rest of ``node`` on another;
    returns when ``direct`` stops (``stop``, a signal, the context's shutdown), after the
    executor's thread has ended and the executor is shut down. Stops, joins, destroys: in
    that order, so that no wait ever holds an entity being destroyed."""
    executor = SingleThreadedExecutor(context=node.context)
    executor.add_node(node)
    done = threading.Event()

    def serve() -> None:
        # spin_once with a timeout, not spin(): rclpy 7.1.6's Executor.shutdown destroys its
        # guard conditions without waiting for a thread in spin() (a native crash); this
        # thread leaves by itself within POLL_S, and only then is the executor shut down
        while not done.is_set() and node.context.ok():
            executor.spin_once(timeout_sec=POLL_S)

    thread = threading.Thread(target=serve, name="rclpy-executor", daemon=True)
    thread.start()
    try:
        direct.spin()
    finally:
        done.set()
        thread.join()
        executor.shutdown()
        direct.destroy()
