"""A subscription served straight from its own wait set, beside rclpy's executor.

Why: rclpy's (Jazzy) executor rebuilds its wait set in Python and wraps every callback in a
task for each message it dispatches. Measured here at 1 kHz (``bench --node --baseline``),
a relay that does nothing else spends 54-61 % of a core that way, 19-23 % served like this.
On a 2-core machine the CPU saved is latency saved: every process that handles the stream
competes for the same cores.

How: the subscription is created in a callback group whose entities rclpy's executor never
runs; ``spin`` waits on the subscription, its QoS-event handlers (message lost, incompatible
type) and rclpy's SIGINT/SIGTERM guard condition, and calls their callbacks on the calling
thread. The event handlers must be served here too: rmw_fastrtps wakes a wait set that holds
a subscription's events at every message the subscription receives, so in the executor's
they would cost as much as the messages did. The executor, on another thread, keeps serving
the node's timers and services: callbacks of both threads must share a lock. This is what
``rclpy.wait_for_message`` does for one message, kept open.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Any

from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.signals import SignalHandlerGuardCondition

RCLError = _rclpy.RCLError
# how often the wait returns to check the context and the stop request without a message
POLL_NS = 100_000_000


class _ServedHere(ReentrantCallbackGroup):
    """A callback group that rclpy's executor leaves alone: ``spin`` serves its entities."""

    def can_execute(self, entity: Any) -> bool:
        return False

    def beginning_execution(self, entity: Any) -> bool:
        return False


class DirectSubscription:
    """``node.create_subscription(..., raw=True)`` whose messages ``spin`` delivers."""

    def __init__(self, node: Node, msg_type: type, topic: str, callback: Callable[[bytes], None],
                 qos: Any, **kwargs: Any) -> None:
        self.sub = node.create_subscription(msg_type, topic, callback, qos, raw=True,
                                            callback_group=_ServedHere(), **kwargs)
        self.callback = callback
        self._context = node.context
        self._sigint = SignalHandlerGuardCondition(node.context)
        self._stop = threading.Event()

    @property
    def topic_name(self) -> str:
        return self.sub.topic_name

    def take(self) -> bytes | None:
        """The next queued message without waiting, else None."""
        with self.sub.handle:
            taken = self.sub.handle.take_message(self.sub.msg_type, True)
        return None if taken is None else taken[0]

    def spin(self) -> None:
        """Deliver messages until the context shuts down or ``stop`` is called."""
        events = list(self.sub.event_handlers)
        try:
            ws = _rclpy.WaitSet(1, 1, 0, 0, 0, len(events), self._context.handle)
            handle = self.sub.handle
            while self._context.ok() and not self._stop.is_set():
                ws.clear_entities()
                ws.add_subscription(handle)
                ws.add_guard_condition(self._sigint.handle)
                for ev in events:
                    ev.add_to_wait_set(ws)
                ws.wait(POLL_NS)  # releases the GIL; a signal's guard condition ends it at once
                while (raw := self.take()) is not None:
                    self.callback(raw)
                for ev in events:
                    if ev.is_ready(ws) and (status := ev.take_data()) is not None:
                        ev.callback(status)
        except RCLError:
            if self._context.ok():
                raise
            # else a signal shut the context down under us (rclpy's handler runs on its own)

    def stop(self) -> None:
        self._stop.set()

    def destroy(self) -> None:
        self._sigint.destroy()


def spin_beside(node: Node, direct: DirectSubscription) -> None:
    """``direct.spin()`` on this thread, rclpy's executor for the rest of ``node`` on another;
    returns when the context shuts down (SIGINT/SIGTERM) or ``direct.stop()`` is called, with
    both stopped. KeyboardInterrupt passes through, after the executor has stopped."""
    executor = SingleThreadedExecutor(context=node.context)
    executor.add_node(node)

    def serve() -> None:
        try:
            executor.spin()
        except (ExternalShutdownException, RCLError):
            # a signal shuts the context down whenever it comes, also while the executor
            # builds its wait set (RCLError: context not valid)
            if node.context.ok():
                raise

    thread = threading.Thread(target=serve, name="rclpy-executor", daemon=True)
    thread.start()
    try:
        direct.spin()
    finally:
        executor.shutdown(timeout_sec=0)
        thread.join(timeout=5.0)
        direct.destroy()
