"""rosbag2 bags: writing (MCAP, Jazzy metadata v9), reading (MCAP and sqlite3, v5-v9,
through rosbags), summary and recovery. Needs no rclpy.

The names below are loaded on first use (PEP 562), so that importing one light module
of the package (``bag.errors`` for the CLI's error handling, say) does not import the
reader, the writer, mcap and numba with it.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from .errors import BagError, SchemaError, UnfinalisedBagError

if TYPE_CHECKING:
    from .metadata import RELIABLE, SENSOR_DATA, Qos
    from .reader import HUB_JOINT, HUB_TOPIC, FlywheelInput, bag_summary, open_bag, read_flywheel, read_hub
    from .recover import RecoveryReport, recover
    from .writer import BagWriter, Topic, WriteBatch

_LAZY = {"RELIABLE": "metadata", "SENSOR_DATA": "metadata", "Qos": "metadata",
         "FlywheelInput": "reader", "bag_summary": "reader", "open_bag": "reader",
         "read_flywheel": "reader", "read_hub": "reader", "HUB_JOINT": "reader",
         "HUB_TOPIC": "reader", "RecoveryReport": "recover", "recover": "recover",
         "BagWriter": "writer", "Topic": "writer", "WriteBatch": "writer"}

__all__ = [
    "HUB_JOINT",
    "HUB_TOPIC",
    "RELIABLE",
    "SENSOR_DATA",
    "BagError",
    "BagWriter",
    "FlywheelInput",
    "Qos",
    "RecoveryReport",
    "SchemaError",
    "Topic",
    "UnfinalisedBagError",
    "WriteBatch",
    "bag_summary",
    "open_bag",
    "read_flywheel",
    "read_hub",
    "recover",
]


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        module = importlib.import_module(f".{_LAZY[name]}", __name__)
        # all of the module's names at once: importing ``.recover`` sets this package's
        # attribute ``recover`` to the submodule, which the function must replace
        globals().update({k: getattr(module, k) for k, m in _LAZY.items() if m == _LAZY[name]})
        return globals()[name]
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
