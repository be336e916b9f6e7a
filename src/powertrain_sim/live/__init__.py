"""The live estimator without ROS: the monitor (estimator, rates, levels, events) and the
session (input queue and decoding, publishing and recording, counters, latency)."""

from .monitor import ERROR, OK, STALE, WARN, Monitor, Status, Thresholds
from .session import InputSpec, LiveSession, RecordingSpec

__all__ = ["ERROR", "OK", "STALE", "WARN", "InputSpec", "LiveSession", "Monitor", "RecordingSpec",
           "Status", "Thresholds"]
