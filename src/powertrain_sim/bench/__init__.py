"""Benchmarks, one module per ``powertrain-sim bench`` subcommand.

``stepper`` (real-time factor, speed-up over solve_ivp), ``estimate`` (bag in, bag out),
``analyze`` (the report of a recording), ``io`` (import and export), ``startup`` (whole
commands as new processes) and ``node`` (the live node over DDS; the only one that
imports rclpy). Each module has a ``run_*`` function
returning JSON-ready figures and a ``DURATION_S`` default; ``cli.bench`` lists them.
"""

from __future__ import annotations

import importlib
import platform
from typing import Any

# Kept importable from here as before the split (tests, scripts); loaded on first use, so
# that importing the package costs nothing and never imports rclpy.
_MOVED = {"accuracy_errors": "stepper", "meets_bar": "stepper", "run_bench": "stepper",
          "run_estimate_bench": "estimate", "run_analyze_bench": "analyze",
          "run_io_bench": "io"}


def machine() -> str:
    """The processor and Python version, recorded with every benchmark's figures."""
    return f"{platform.processor() or platform.machine()}, {platform.python_version()}"


def __getattr__(name: str) -> Any:
    if name in _MOVED:
        return getattr(importlib.import_module(f".{_MOVED[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
