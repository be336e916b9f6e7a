"""Rebuild a readable bag from one whose recorder was killed.

A killed recorder leaves an MCAP without summary, indexes or footer, possibly cut inside
a chunk, and a ``metadata.yaml`` from its last periodic write. Recovery reads every
complete record with mcap's non-seeking reader (out of log-time order, which is what
works on a file that ends badly), writes a new, complete MCAP with the same schemas,
channels (QoS and type hash kept) and messages, a fresh ``rosbag2`` record, keeps the original as
``*.mcap.truncated``, and writes a metadata.yaml that matches the recovered content.
"""

from __future__ import annotations

import os
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

from mcap.exceptions import McapError
from mcap.reader import NonSeekingReader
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


def recover(bag_dir: str | Path) -> RecoveryReport:
    bag_dir = Path(bag_dir)
    files = sorted(bag_dir.glob("*.mcap")) if bag_dir.is_dir() else []
    if not files:
        raise BagError(f"{bag_dir}: no .mcap file to recover")
    if len(files) > 1:
        raise BagError(f"{bag_dir}: split bags are not supported by recover")
    src = files[0]
    schemas, channels, messages = {}, {}, []
    complete = True
    with src.open("rb") as fh:
        reader = NonSeekingReader(fh, validate_crcs=False)
        try:
            for schema, channel, message in reader.iter_messages(log_time_order=False):
                if schema is not None:
                    schemas[schema.id] = schema
                channels[channel.id] = channel
                messages.append(message)
        except (McapError, EOFError, ValueError, OSError, KeyError):
            complete = False
    if not channels:
        raise BagError(f"{src}: no complete message found; nothing to recover")
    tmp = src.with_suffix(".mcap.recovering")
    counts: Counter[str] = Counter()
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
        start = min(m.log_time for m in messages)
        end = max(m.log_time for m in messages)
        info = bag_info_dict(topics, counts, start, end, src.name, "", _custom_data(bag_dir))
        w.add_metadata("rosbag2", {"serialized_metadata": dump_info(info)})
        w.finish()
    if not complete:
        os.replace(src, src.with_suffix(".mcap.truncated"))
    os.replace(tmp, src)
    write_metadata_yaml(bag_dir, info)
    return RecoveryReport(str(bag_dir), len(messages), dict(counts), complete)


def _custom_data(bag_dir: Path) -> dict[str, str] | None:
    import yaml

    try:
        info = yaml.safe_load((bag_dir / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
        return info.get("custom_data") or None
    except (OSError, KeyError, TypeError, yaml.YAMLError):
        return None
