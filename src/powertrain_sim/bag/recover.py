"""Rebuild a readable bag from one whose recorder was killed.

A killed recorder leaves an MCAP without summary, indexes or footer, possibly cut inside
a chunk, and a ``metadata.yaml`` from its last periodic write. Recovery reads every
complete record with mcap's stream reader (front to back, which is what works on a file
that ends badly), writes a new, complete MCAP with the same schemas, channels (QoS and
type hash kept) and messages and a fresh ``rosbag2`` record, and a metadata.yaml that
matches the recovered content. Nothing is lost: the MCAP and metadata.yaml it replaces
stay beside the new ones as ``NAME_0.mcap.orig`` and ``metadata.yaml.orig``.
"""

from __future__ import annotations

import os
import shutil
import struct
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from mcap.exceptions import McapError
from mcap.records import Channel, Message, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer

from .. import __version__
from .errors import BagError
from .metadata import Qos, TopicInfo, bag_info_dict, dump_info, write_metadata_yaml


@dataclass(frozen=True)
class RecoveryReport:
    bag: str
    messages: int
    topics: dict[str, int]
    complete: bool  # the original was already complete (nothing was lost)


def _qos_from_channel(meta: dict[str, str]) -> Qos:
    import yaml

    try:
        prof = yaml.safe_load(meta.get("offered_qos_profiles", "")) or [{}]
        p = prof[0]
        return Qos(str(p.get("reliability", "reliable")), str(p.get("durability", "volatile")),
                   str(p.get("history", "keep_last")), int(p.get("depth", 10)))
    except (yaml.YAMLError, AttributeError, IndexError, TypeError, ValueError):
        return Qos()


def _backup(path: Path) -> Path | None:
    """Copy ``path`` to ``path.orig`` unless that exists (then it holds an older original,
    which is the one worth keeping); the backup of what recovery is about to replace."""
    backup = path.with_name(path.name + ".orig")
    if not path.exists():
        return None
    if not backup.exists():
        shutil.copy2(path, backup)
    return backup


def _read_records(src: Path) -> tuple[dict[int, Any], dict[int, Any], list[Any], bool]:
    """Schemas, channels and messages of every complete record (inside chunks too), and
    whether the file was complete. Channels count without messages: a recorder killed
    before its first message leaves a valid, empty bag."""
    schemas: dict[int, Any] = {}
    channels: dict[int, Any] = {}
    messages: list[Any] = []
    complete = True
    with src.open("rb") as fh:
        try:
            for rec in StreamReader(fh, skip_magic=False, emit_chunks=False,
                                    validate_crcs=False).records:
                if isinstance(rec, Schema):
                    schemas[rec.id] = rec
                elif isinstance(rec, Channel):
                    channels[rec.id] = rec
                elif isinstance(rec, Message) and rec.channel_id in channels:
                    messages.append(rec)
        except (McapError, EOFError, ValueError, OSError, KeyError, struct.error):
            complete = False
    return schemas, channels, messages, complete


def recover(bag_dir: str | Path) -> RecoveryReport:
    """Rewrite the bag's MCAP and metadata.yaml from every complete record of the MCAP.

    The files replaced are kept beside them as ``NAME_0.mcap.orig`` and
    ``metadata.yaml.orig`` (an existing ``.orig`` is left alone: it is the older original).
    A bag whose recorder was killed before the first message becomes a valid, empty bag.
    """
    bag_dir = Path(bag_dir)
    files = sorted(bag_dir.glob("*.mcap")) if bag_dir.is_dir() else []
    if not files:
        raise BagError(f"{bag_dir}: no .mcap file to recover")
    if len(files) > 1:
        raise BagError(f"{bag_dir}: split bags are not supported by recover")
    src = files[0]
    schemas, channels, messages, complete = _read_records(src)
    if not channels:  # killed before even the channels reached the disk: metadata.yaml has them
        schemas, channels = _declared(bag_dir)
        if not channels and not complete:
            raise BagError(f"{src}: no complete channel record and no topics in metadata.yaml; "
                           "nothing to recover")
    custom = _custom_data(bag_dir)
    tmp = src.with_suffix(".mcap.recovering")
    counts: Counter[str] = Counter({c.topic: 0 for c in channels.values()})
    with tmp.open("wb") as out:
        w = Writer(out, compression=CompressionType.NONE)
        w.start(profile="ros2", library=f"powertrain_sim/{__version__} recover")
        sid = {k: w.register_schema(s.name, s.encoding, s.data) for k, s in schemas.items()}
        cid = {k: w.register_channel(c.topic, c.message_encoding, sid.get(c.schema_id, 0),
                                     dict(c.metadata)) for k, c in channels.items()}
        for m in sorted(messages, key=lambda m: m.log_time):
            w.add_message(cid[m.channel_id], m.log_time, m.data, m.publish_time, m.sequence)
            counts[channels[m.channel_id].topic] += 1
        topics = [TopicInfo(c.topic, schemas[c.schema_id].name if c.schema_id in schemas else "",
                            _qos_from_channel(dict(c.metadata)), c.metadata.get("topic_type_hash", ""))
                  for c in channels.values()]
        start = min((m.log_time for m in messages), default=0)
        end = max((m.log_time for m in messages), default=0)
        info = bag_info_dict(topics, counts, start, end, src.name, "", custom)
        w.add_metadata("rosbag2", {"serialized_metadata": dump_info(info)})
        w.finish()
    _backup(src)
    _backup(bag_dir / "metadata.yaml")
    os.replace(tmp, src)
    write_metadata_yaml(bag_dir, info)
    return RecoveryReport(str(bag_dir), len(messages), dict(counts), complete)


def _declared(bag_dir: Path) -> tuple[dict[int, Any], dict[int, Any]]:
    """Schemas and channels rebuilt from the topics metadata.yaml declares (written at open)."""
    import yaml

    from .schemas import SchemaError, schema_text

    try:
        info = yaml.safe_load((bag_dir / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
        entries = [e["topic_metadata"] for e in info.get("topics_with_message_count") or []]
    except (OSError, KeyError, TypeError, yaml.YAMLError):
        return {}, {}
    schemas: dict[int, Any] = {}
    channels: dict[int, Any] = {}
    by_type: dict[str, int] = {}
    for meta in entries:
        try:
            name, msgtype = str(meta["name"]), str(meta["type"])
            if msgtype not in by_type:
                by_type[msgtype] = len(by_type) + 1
                schemas[by_type[msgtype]] = Schema(id=by_type[msgtype], name=msgtype,
                                                   encoding="ros2msg",
                                                   data=schema_text(msgtype).encode())
        except (KeyError, TypeError, SchemaError):
            continue
        qos = meta.get("offered_qos_profiles", "")
        cid = len(channels) + 1
        channels[cid] = Channel(
            id=cid, topic=name, message_encoding=str(meta.get("serialization_format") or "cdr"),
            schema_id=by_type[msgtype],
            metadata={"offered_qos_profiles": qos if isinstance(qos, str) else yaml.safe_dump(qos),
                      "topic_type_hash": str(meta.get("type_description_hash", ""))})
    return schemas, channels


def _custom_data(bag_dir: Path) -> dict[str, str] | None:
    import yaml

    try:
        info = yaml.safe_load((bag_dir / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
        return info.get("custom_data") or None
    except (OSError, KeyError, TypeError, yaml.YAMLError):
        return None
