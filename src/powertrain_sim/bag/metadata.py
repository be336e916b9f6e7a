"""rosbag2 ``metadata.yaml``, version 9 (Jazzy), and the QoS profiles it records."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from ..fsutil import atomic_write_text

VERSION = 9
ZERO = {"sec": 0, "nsec": 0}


@dataclass(frozen=True)
class Qos:
    """The QoS a publisher offered, as rosbag2 records it."""

    reliability: str = "reliable"  # reliable | best_effort
    durability: str = "volatile"  # volatile | transient_local
    history: str = "keep_last"
    depth: int = 10

    def as_dict(self) -> dict[str, Any]:
        return {
            "history": self.history, "depth": self.depth, "reliability": self.reliability,
            "durability": self.durability, "deadline": dict(ZERO), "lifespan": dict(ZERO),
            "liveliness": "automatic", "liveliness_lease_duration": dict(ZERO),
            "avoid_ros_namespace_conventions": False,
        }


RELIABLE = Qos()
SENSOR_DATA = Qos(reliability="best_effort", depth=5)


@dataclass(frozen=True)
class TopicInfo:
    name: str
    type: str
    qos: Qos
    type_hash: str


@dataclass(frozen=True)
class FileInfo:
    """One MCAP file of a (split) bag: its name, first and last log time, message count."""

    path: str
    start_ns: int
    end_ns: int
    messages: int

    def as_dict(self) -> dict[str, Any]:
        start, end = (self.start_ns, self.end_ns) if self.messages else (0, 0)
        return {"path": self.path, "starting_time": {"nanoseconds_since_epoch": int(start)},
                "duration": {"nanoseconds": int(end - start)}, "message_count": int(self.messages)}


def bag_info_dict(
    topics: Sequence[TopicInfo],
    counts: Mapping[str, int],
    start_ns: int,
    end_ns: int,
    files: str | Sequence[FileInfo],
    compression: str,
    custom_data: Mapping[str, str] | None,
) -> dict[str, Any]:
    """The mapping under ``rosbag2_bagfile_information``. ``files``: the bag's MCAP files
    in order (one name: a single file holding everything). ``compression`` is rosbag2's
    file/message compression, which MCAP chunk compression is not: rosbag2 leaves it empty
    for zstd chunks, and ``ros2 bag play`` refuses a bag that names a format without a mode."""
    total = sum(counts.values())
    if total == 0:
        start_ns = end_ns = 0
    duration = {"nanoseconds": int(end_ns - start_ns)}
    start = {"nanoseconds_since_epoch": int(start_ns)}
    if isinstance(files, str):
        files = [FileInfo(files, start_ns, end_ns, total)]
    return {
        "version": VERSION,
        "storage_identifier": "mcap",
        "duration": duration,
        "starting_time": start,
        "message_count": total,
        "topics_with_message_count": [
            {
                "topic_metadata": {
                    "name": t.name, "type": t.type, "serialization_format": "cdr",
                    "offered_qos_profiles": [t.qos.as_dict()],
                    "type_description_hash": t.type_hash,
                },
                "message_count": int(counts.get(t.name, 0)),
            }
            for t in topics
        ],
        "compression_format": compression,
        "compression_mode": "",
        "relative_file_paths": [f.path for f in files],
        "files": [f.as_dict() for f in files],
        "custom_data": dict(custom_data) if custom_data else None,
        "ros_distro": "jazzy",
    }


# libyaml's emitter where PyYAML has it: the live recorder rewrites metadata.yaml every
# few seconds, and the pure-Python emitter took ~11 ms of the node's callback for it
_DUMPER = getattr(yaml, "CSafeDumper", yaml.SafeDumper)


def _yaml(data: object) -> str:
    return yaml.dump(data, Dumper=_DUMPER, sort_keys=False, default_flow_style=False, width=1000)


def dump_info(info: Mapping[str, Any]) -> str:
    """YAML of the info mapping (the ``serialized_metadata`` of the MCAP record)."""
    return _yaml(dict(info))


def write_metadata_yaml(bag_dir: Path, info: Mapping[str, Any]) -> None:
    atomic_write_text(bag_dir / "metadata.yaml", _yaml({"rosbag2_bagfile_information": dict(info)}))


def qos_yaml(qos: Qos) -> str:
    """The channel metadata value ``offered_qos_profiles``: a YAML list of one profile."""
    return _yaml([qos.as_dict()])
