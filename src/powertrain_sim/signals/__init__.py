"""Signals around the model: synthetic flywheel inputs and the transient metrics."""

from .inputs import FlywheelTrace, load_trace, ramp_trace, shutdown_trace, startup_trace
from .metrics import RunningMetrics, TransientMetrics, transient_metrics

__all__ = [
    "FlywheelTrace",
    "RunningMetrics",
    "TransientMetrics",
    "load_trace",
    "ramp_trace",
    "shutdown_trace",
    "startup_trace",
    "transient_metrics",
]
