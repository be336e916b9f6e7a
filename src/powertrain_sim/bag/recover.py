"""Rebuild a readable bag from one whose recorder was killed.

A killed recorder leaves its open MCAP file without summary, indexes or footer, possibly
cut inside a chunk (the files of a split bag before it are complete), and a
``metadata.yaml`` from its last periodic write. Recovery rewrites each incomplete file from
its complete records, read with mcap's stream reader (front to back, which is what works on
a file that ends badly): the same schemas, channels (QoS and type hash kept), messages and
chunk compression, a fresh ``rosbag2`` record, summary and footer; then a metadata.yaml
that lists every file with what it holds. Complete files are left as they are, and a
complete bag whose metadata.yaml matches its files is not touched at all (``force``
rewrites it anyway). Nothing is lost: what it replaces stays beside the new files as
``NAME_i.mcap.orig`` and ``metadata.yaml.orig``.
"""

from __future__ import annotations

import os
import re
import shutil
import struct
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.records import Channel, Chunk, Message, Schema
from mcap.stream_reader import StreamReader

from .. import __version__
from .errors import BagError
from .mcapfile import McapFile
from .metadata import FileInfo, Qos, TopicInfo, bag_info_dict, dump_info, write_metadata_yaml

#: messages a recovered file's chunks hold (~1 MB of the node's messages)
CHUNK_MESSAGES = 4000


@dataclass(frozen=True)
class RecoveryReport:
    bag: str
    messages: int
    topics: dict[str, int]
    complete: bool  # the original was already complete (nothing was lost)
    rewritten: tuple[str, ...] = ()  # the MCAP files rewritten
    metadata_rewritten: bool = False


@dataclass
class _FileContent:
    schemas: dict[int, Any]
    channels: dict[int, Any]
    counts: dict[int, int]  # by channel id
    start_ns: int
    end_ns: int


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


def _read_records(src: Path) -> tuple[dict[int, Any], dict[int, Any], list[Any], bool, str]:
    """Schemas, channels and messages of every complete record (inside chunks too), whether
    the file was complete and its chunks' compression. Channels count without messages: a
    recorder killed before its first message leaves a valid, empty bag."""
    schemas: dict[int, Any] = {}
    channels: dict[int, Any] = {}
    messages: list[Any] = []
    complete = True
    compression = ""
    with src.open("rb") as fh:
        try:  # the first chunk's compression, kept by the rewrite
            for rec in StreamReader(fh, skip_magic=False, emit_chunks=True, validate_crcs=False).records:
                if isinstance(rec, Chunk):
                    compression = rec.compression
                    break
        except (McapError, EOFError, ValueError, OSError, KeyError, struct.error):
            pass
        fh.seek(0)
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
    return schemas, channels, messages, complete, compression


def _summary(src: Path) -> _FileContent | None:
    """What a complete file holds, from its summary; None when it is not complete (no
    footer, or a summary that does not read)."""
    try:
        with src.open("rb") as fh:
            size = fh.seek(0, 2)
            if size < 16:
                return None
            fh.seek(size - 8)
            if fh.read(8) != b"\x89MCAP0\r\n":
                return None
            fh.seek(0)
            reader = make_reader(fh)
            summary = reader.get_summary()
            if summary is None:
                return None
            st = summary.statistics
            if st is not None:
                return _FileContent(dict(summary.schemas), dict(summary.channels),
                                    dict(st.channel_message_counts), st.message_start_time,
                                    st.message_end_time)
            counts: Counter[int] = Counter()  # a summary without statistics: count them
            times = []
            for _, channel, message in reader.iter_messages(log_time_order=False):
                counts[channel.id] += 1
                times.append(message.log_time)
            return _FileContent(dict(summary.schemas), dict(summary.channels), dict(counts),
                                min(times, default=0), max(times, default=0))
    except (McapError, EOFError, ValueError, OSError, KeyError, struct.error):
        return None


def _rewrite(src: Path, schemas: dict[int, Any], channels: dict[int, Any], messages: list[Any],
             compression: str, info: dict[str, Any]) -> None:
    """A complete MCAP in place of ``src`` (the original kept as ``.orig``)."""
    tmp = src.with_suffix(".mcap.recovering")
    with tmp.open("wb") as out:
        mc = McapFile(out, "ros2", f"powertrain_sim/{__version__} recover", compression)
        sid = {k: mc.add_schema(s.name, s.encoding, s.data) for k, s in schemas.items()}
        cid = {k: mc.add_channel(c.topic, c.message_encoding, sid.get(c.schema_id, 0),
                                 dict(c.metadata)) for k, c in channels.items()}
        messages = sorted(messages, key=lambda m: m.log_time)
        for i in range(0, len(messages), CHUNK_MESSAGES):
            part = messages[i:i + CHUNK_MESSAGES]
            mc.add_messages(np.array([cid[m.channel_id] for m in part], dtype=np.uint16),
                            np.array([m.log_time for m in part], dtype=np.uint64),
                            np.array([m.publish_time for m in part], dtype=np.uint64),
                            [m.data for m in part])
            mc.flush_chunk()
        mc.add_metadata("rosbag2", {"serialized_metadata": dump_info(info)})
        mc.finish()
    _backup(src)
    os.replace(tmp, src)


def _files(bag_dir: Path, meta: dict[str, Any] | None) -> list[Path]:
    """The bag's MCAP files in order: those metadata.yaml lists, then any others on disk
    (a split file begun after its last write), by their index."""
    listed = [bag_dir / str(f) for f in (meta or {}).get("relative_file_paths") or []]
    on_disk = sorted(bag_dir.glob("*.mcap"), key=_index)
    return [f for f in listed if f.is_file()] + [f for f in on_disk if f not in listed]


def _index(path: Path) -> tuple[int, str]:
    m = re.search(r"_(\d+)\.mcap$", path.name)
    return (int(m.group(1)) if m else -1, path.name)


def _metadata(bag_dir: Path) -> dict[str, Any] | None:
    import yaml

    try:
        info = yaml.safe_load((bag_dir / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
        return info if isinstance(info, dict) else None
    except (OSError, KeyError, TypeError, yaml.YAMLError):
        return None


def recover(bag_dir: str | Path, force: bool = False) -> RecoveryReport:
    """Make a bag readable: rewrite each incomplete MCAP file from its complete records and
    metadata.yaml from what the files hold.

    Complete files are not rewritten, and a complete bag with a matching metadata.yaml is
    left untouched (``force``: rewritten anyway, chunk compression kept). Whatever is
    replaced is kept beside as ``NAME_i.mcap.orig`` and ``metadata.yaml.orig`` (an existing
    ``.orig`` is left alone: it is the older original). A bag whose recorder was killed
    before the first message becomes a valid, empty bag.
    """
    bag_dir = Path(bag_dir)
    meta = _metadata(bag_dir) if bag_dir.is_dir() else None
    files = _files(bag_dir, meta) if bag_dir.is_dir() else []
    if not files:
        raise BagError(f"{bag_dir}: no .mcap file to recover")
    contents: list[_FileContent] = []
    todo: list[tuple[Path, _FileContent, list[Any], str]] = []
    complete = True
    for src in files:
        done = _summary(src)
        complete = complete and done is not None
        if done is not None and not force:
            contents.append(done)
            continue
        schemas, channels, messages, _, compression = _read_records(src)
        if not channels:  # killed before even the channels reached the disk: metadata.yaml has them
            schemas, channels = _declared(bag_dir)
            if not channels:
                raise BagError(f"{src}: no complete channel record and no topics in metadata.yaml; "
                               "nothing to recover")
        counts = Counter(m.channel_id for m in messages)
        content = _FileContent(schemas, channels, {k: counts.get(k, 0) for k in channels},
                               min((m.log_time for m in messages), default=0),
                               max((m.log_time for m in messages), default=0))
        contents.append(content)
        todo.append((src, content, messages, compression))
    info = _bag_info(files, contents, (meta or {}).get("custom_data") or None)
    for src, content, messages, compression in todo:
        _rewrite(src, content.schemas, content.channels, messages, compression, info)
    stale = bool(todo) or not _same(meta, info)
    if stale:
        _backup(bag_dir / "metadata.yaml")
        write_metadata_yaml(bag_dir, info)
    topics = {e["topic_metadata"]["name"]: e["message_count"] for e in info["topics_with_message_count"]}
    return RecoveryReport(str(bag_dir), int(info["message_count"]), topics, complete,
                          tuple(p.name for p, *_ in todo), stale)


def _bag_info(files: list[Path], contents: list[_FileContent],
              custom: dict[str, str] | None) -> dict[str, Any]:
    """metadata.yaml's mapping for these files: topics in the order first seen."""
    topics: dict[str, TopicInfo] = {}
    counts: Counter[str] = Counter()
    infos = []
    for src, c in zip(files, contents, strict=True):
        for cid, ch in c.channels.items():
            if ch.topic not in topics:
                schema = c.schemas.get(ch.schema_id)
                topics[ch.topic] = TopicInfo(ch.topic, schema.name if schema else "",
                                             _qos_from_channel(dict(ch.metadata)),
                                             ch.metadata.get("topic_type_hash", ""))
            counts[ch.topic] += int(c.counts.get(cid, 0))
        infos.append(FileInfo(src.name, c.start_ns, c.end_ns, sum(c.counts.values())))
    busy = [f for f in infos if f.messages]
    start = min((f.start_ns for f in busy), default=0)
    end = max((f.end_ns for f in busy), default=0)
    return bag_info_dict(list(topics.values()), {t: counts[t] for t in topics}, start, end,
                         infos, "", custom)


def _same(meta: dict[str, Any] | None, info: dict[str, Any]) -> bool:
    """Whether metadata.yaml already says what the files hold (files, counts, times)."""
    if meta is None:
        return False
    try:
        def topics(m: dict[str, Any]) -> dict[str, int]:
            return {e["topic_metadata"]["name"]: int(e["message_count"])
                    for e in m.get("topics_with_message_count") or []}

        return (meta.get("relative_file_paths") == info["relative_file_paths"]
                and int(meta.get("message_count", -1)) == info["message_count"]
                and topics(meta) == topics(info)
                and meta.get("starting_time") == info["starting_time"]
                and meta.get("duration") == info["duration"])
    except (KeyError, TypeError, ValueError):
        return False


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
