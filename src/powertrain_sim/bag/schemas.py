"""ROS 2 message definitions for MCAP schemas and channel metadata, from rosbags.

A ``ros2msg`` schema is the type's definition followed, for every nested type (each once,
depth first), by a line of 80 '=' and ``MSG: pkg/Type`` and that type's definition;
the channel's ``topic_type_hash`` is the type's RIHS01 hash. Both come from rosbags'
Jazzy type store (``generate_msgdef``, ``hash_rihs01``), so writing a bag needs no ROS
message package installed. rosbags writes the definitions normalised (no comments or
blank lines, nested types with their package); the hashes equal those the message
packages install (tests/test_bag_format.py compares both with the installed files).
The types this project writes are looked up first in ``known_types`` (the same values,
checked against the store by a test), so that writing a bag builds no type store.
"""

from __future__ import annotations

from functools import cache
from typing import Any

from .errors import SchemaError
from .known_types import KNOWN

__all__ = ["SchemaError", "schema_text", "type_hash"]


@cache
def _store() -> Any:
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_JAZZY)


def _full(type_name: str) -> str:
    parts = type_name.split("/")
    if len(parts) == 3 and parts[1] == "msg":
        return type_name
    if len(parts) == 2:
        return f"{parts[0]}/msg/{parts[1]}"
    raise SchemaError(f"not a message type name: {type_name!r}")


@cache
def schema_text(type_name: str) -> str:
    """The concatenated ros2msg definition of ``pkg/msg/Type`` with its dependencies."""
    full = _full(type_name)
    if full in KNOWN:
        return KNOWN[full][0]
    if full not in _store().fielddefs:
        raise SchemaError(f"{full}: not a ROS 2 Jazzy message type known to rosbags")
    text, _ = _store().generate_msgdef(full, ros_version=2)
    return text


@cache
def type_hash(type_name: str) -> str:
    """RIHS01 hash of ``pkg/msg/Type``."""
    full = _full(type_name)
    if full in KNOWN:
        return KNOWN[full][1]
    if full not in _store().fielddefs:
        raise SchemaError(f"{full}: not a ROS 2 Jazzy message type known to rosbags")
    return str(_store().hash_rihs01(full))
