"""Start and stop rclpy the same way in every process of ours (node, replay, demo, bench).

rclpy's own signal handling is off: its signal thread walks a list of guard conditions
without a lock while another thread may be destroying one (a native crash at SIGINT in
rclpy 7.1.6, the class of ros2/rclpy#215 and #253). SIGINT and SIGTERM set the flag of
``powertrain_sim.interrupt`` instead; our loops look at it, stop their threads, join them,
and only then destroy what those threads waited on.
"""

from __future__ import annotations

from collections.abc import Sequence

import rclpy
from rclpy.signals import SignalHandlerOptions

from .. import interrupt


def init(args: Sequence[str] | None = None) -> None:
    """``rclpy.init`` without rclpy's signal handlers; SIGINT/SIGTERM go to ``interrupt``."""
    interrupt.install()
    rclpy.init(args=list(args) if args is not None else None,
               signal_handler_options=SignalHandlerOptions.NO)


def shutdown() -> None:
    """``rclpy.shutdown`` if the context is still up (call after every node is destroyed)."""
    if rclpy.ok():
        rclpy.shutdown()
