"""Benchmarks, one module per ``powertrain-sim bench`` subcommand.

``stepper`` (real-time factor, speed-up over solve_ivp), ``estimate`` (bag in, bag out),
``analyze`` (the report of a recording), ``io`` (import and export), ``startup`` (whole
commands as new processes) and ``node`` (the live node over DDS; the only one that
imports rclpy). Each module has a ``run_*`` function
returning JSON-ready figures and a ``DURATION_S`` default; ``cli.bench`` lists them.
"""

from __future__ import annotations

import importlib
from typing import Any

# Kept importable from here as before the split (tests, scripts); loaded on first use, so
# that importing the package costs nothing and never imports rclpy.
_MOVED = {"accuracy_errors": "stepper", "meets_bar": "stepper", "run_bench": "stepper",
          "run_estimate_bench": "estimate", "run_analyze_bench": "analyze",
          "run_io_bench": "io"}


NODE_INPUTS = ("engine", "sawtooth")
"""The flywheel speeds ``bench node``'s publisher sends (rad/s), here so that the CLI lists
them without importing rclpy. "engine": a 4-cylinder's idle, 80 rad/s (764 rpm) with its
firing-order ripple (2nd engine order, 25 Hz, 4 rad/s; 4th, 1 rad/s), the hub speed the
config's model response to it with the observer's sensor noise (0.7 rad/s rms, seeded) as a
vehicle's pickups would give; "sawtooth", the stress input of the measurements before
2026-12-25: 80 to 129 rad/s in 1 rad/s steps, falling back every 50 ms (a 49 rad/s jump no
flywheel makes), the hub 0 to 3 rad/s below the flywheel, unrelated to the model's response:
its members switch 2.55 times a sample against 1.83 on a truth case."""


def machine() -> str:
    """The processor and Python version, recorded with every benchmark's figures."""
    import platform

    return f"{platform.processor() or platform.machine()}, {platform.python_version()}"


def __getattr__(name: str) -> Any:
    if name in _MOVED:
        return getattr(importlib.import_module(f".{_MOVED[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
