"""driveline_estimator: the live node. Wiring only (``wiring``); the logic is ``live.LiveSession``.

Subscribes ``flywheel/joint_states`` (or a Float64), hands each message to the session,
publishes the topics of ``outputs`` (CDR bytes from the shared encoder), ``/diagnostics``,
``driveline/events`` and ``driveline/orders``; serves ``~/reset_metrics`` (std_srvs/Trigger).
The input is served on the main thread (``direct``), timers, services and /clock by
rclpy's executor on another: every callback holds one lock.
The managed (lifecycle) node with the same wiring is ``managed``.
"""

from __future__ import annotations

import gc
from pathlib import Path
from typing import Any

from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter

from .. import interrupt
from . import runtime
from .direct import DirectSubscription, spin_beside
from .wiring import EVENTS_QOS, NAME, Wiring, compile_kernels, declare_parameters, resolve_config

__all__ = ["EVENTS_QOS", "NAME", "DrivelineEstimator", "compile_kernels", "main"]
_resolve = resolve_config  # the old name (tests, other modules)


class DrivelineEstimator(Node):
    """The plain node: configured and active from construction to ``close``."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NAME, **kwargs)
        declare_parameters(self, strict=True)  # a bad value at start: ValueError, one line
        self.wiring = Wiring(self)
        s = self.wiring.configure()
        self.params = s.params
        # structural parameters are read-only: rclpy itself refuses to set them
        self.add_on_set_parameters_callback(self._on_set)
        self.session = self.wiring.activate()
        assert self.wiring.direct is not None
        self.sub: DirectSubscription = self.wiring.direct
        # rclpy's first log call costs tens of ms (then ~1.4 ms each): pay it here, not in
        # the middle of a stream
        self.get_logger().info(f"ready: {s.mode}, input {self.sub.topic_name}, model {s.model}")

    def _on_set(self, params: list[Parameter]) -> SetParametersResult:
        return self.wiring.on_set(params, structural_fixed=False)

    def close(self) -> Path | None:
        """Step what is pending, then finalise the recording (input counts included)."""
        closed = self.wiring.deactivate()
        self.wiring.cleanup()
        return closed


def main(args: list[str] | None = None) -> int:
    """Entry point: ``powertrain-sim node [--ros-args ...]`` and ``ros2 run``.

    SIGINT and SIGTERM end the spin within ``direct.POLL_S``, whatever the node was doing;
    then the executor thread is joined, the recording finalised, the node destroyed."""
    try:
        runtime.init(args)
    except Exception as exc:  # rclpy reports bad --ros-args as RCLError
        print(f"{NAME}: error: {str(exc).splitlines()[0]}")
        return 2
    node = None
    try:
        node = DrivelineEstimator()
        gc.collect()
        gc.freeze()  # start-up objects out of the collector's way: fewer long pauses later
        spin_beside(node, node.sub)
    except interrupt.Interrupted:
        pass  # a signal while it started: nothing was recorded yet, nothing spins
    except ValueError as exc:
        print(f"{NAME}: error: {exc}")
        return 2
    finally:
        if node is not None:
            node.close()
            node.destroy_node()
        runtime.shutdown()
    return 0
