"""ROS 2 message definitions for MCAP schemas and channel metadata.

A ``ros2msg`` schema is the type's ``.msg`` text followed, for every nested type (each
once, depth first), by a line of 80 '=' and ``MSG: pkg/Type`` and that type's text; the
type hashes (RIHS01) come from the ``.json`` files the message packages install beside
the ``.msg``. Both are looked up in ``<prefix>/share/<pkg>/msg/`` for every prefix in
AMENT_PREFIX_PATH and the running interpreter's prefix (where the PyPI wheels put them).
"""

from __future__ import annotations

import json
import os
import re
import sys
from functools import cache
from pathlib import Path

PRIMITIVES = {
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
    "int32", "uint32", "int64", "uint64", "string", "wstring",
}


class SchemaError(LookupError):
    """A message type whose definition cannot be found."""


def _prefixes() -> list[Path]:
    paths = [Path(p) for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    return [*paths, Path(sys.prefix)]


def _split(type_name: str) -> tuple[str, str]:
    parts = type_name.split("/")
    if len(parts) == 3 and parts[1] == "msg":
        return parts[0], parts[2]
    if len(parts) == 2:
        return parts[0], parts[1]
    raise SchemaError(f"not a message type name: {type_name!r}")


@cache
def _msg_file(type_name: str, suffix: str) -> Path:
    pkg, name = _split(type_name)
    for prefix in _prefixes():
        path = prefix / "share" / pkg / "msg" / f"{name}{suffix}"
        if path.is_file():
            return path
    raise SchemaError(f"no {name}{suffix} of package {pkg} under {[str(p) for p in _prefixes()]}")


def _nested(text: str, pkg: str) -> list[str]:
    """Field types of a .msg text that are messages, as written ('pkg/Type' or 'Type')."""
    out = []
    for line in text.splitlines():
        line = line.split("#", 1)[0].strip()
        if not line or "=" in line.split()[0]:
            continue
        words = line.split()
        if len(words) < 2 or "=" in words[1]:  # constants: 'int8 FOO=1'
            continue
        base = re.sub(r"(\[.*\]|<=\d+)$", "", words[0])
        if base in PRIMITIVES or re.match(r"^(w?string)<=\d+$", words[0]):
            continue
        out.append(base if "/" in base else f"{pkg}/{base}")
    return out


@cache
def schema_text(type_name: str) -> str:
    """The concatenated ros2msg definition of ``pkg/msg/Type`` with its dependencies."""
    pkg, _ = _split(type_name)
    top = _msg_file(type_name, ".msg").read_text(encoding="utf-8")
    parts, seen = [top], set()
    stack = list(reversed(_nested(top, pkg)))
    while stack:
        dep = stack.pop()
        if dep in seen:
            continue
        seen.add(dep)
        text = _msg_file(dep, ".msg").read_text(encoding="utf-8")
        parts.append("=" * 80 + f"\nMSG: {dep}\n" + text)
        stack.extend(reversed(_nested(text, dep.split("/")[0])))
    return "\n".join(parts)


@cache
def type_hash(type_name: str) -> str:
    """RIHS01 hash of ``pkg/msg/Type`` as installed."""
    pkg, name = _split(type_name)
    data = json.loads(_msg_file(type_name, ".json").read_text(encoding="utf-8"))
    full = f"{pkg}/msg/{name}"
    for entry in data.get("type_hashes", []):
        if entry.get("type_name") == full:
            return str(entry["hash_string"])
    raise SchemaError(f"no type hash for {full}")
