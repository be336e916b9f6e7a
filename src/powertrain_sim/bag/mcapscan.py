"""Topics' messages straight from a rosbag2 bag's MCAP files: the fast path of ``read_flywheel``
and ``read_driveline``.

Why: rosbags reads each message through several Python calls (a sized read, a BytesIO, a
tuple, a heap merge across chunks): 0.98-1.04 s for the 300 000 messages of a 300 s bag at
1 kHz, against 0.26-0.28 s here (interleaved, one run: docs/performance.md, "Start-up").
Here the mcap library parses each file's summary (channels, chunk indexes, statistics);
only the chunks whose index lists one of the topics' channels are read, checked (CRC) and
decompressed; their messages are located through the message indexes after each chunk
(numpy, checked against the records they point at), or where a chunk has none or they
disagree, by walking its records with one ``struct`` call each.

The order is rosbags': file after file (as metadata.yaml lists them), each file's
messages by log time, equal log times in chunk and record order (a stable sort of the
messages as they lie in the file).

``None`` (the caller reads through rosbags) where this path does not apply: storage other
than MCAP, a file without a summary or its statistics, fewer messages in the indexed
chunks than the statistics count (messages outside chunks), a compression other than none
or zstd. A chunk that fails its CRC or does not decompress raises ``BagError``, as rosbags'
reader fails there too.
"""

from __future__ import annotations

import struct
import zlib
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .errors import BagError

_OP_MESSAGE = 0x05
_MESSAGE_HEAD = struct.Struct("<BQHIQQ")  # opcode, length, channel, sequence, log, publish
_RECORD_HEAD = struct.Struct("<BQ")  # opcode, length
_CHUNK_FIXED = struct.Struct("<BQQQQI")  # opcode, length, start, end, uncompressed size, crc


Messages = tuple[list[bytes], np.ndarray]  # payloads, log times (int64 ns)


def read_topic(path: Path, files: Sequence[str], topic: str) -> Messages | None:
    """``topic``'s messages in the bag's MCAP ``files`` (names in ``path``), in rosbags'
    order; ``None`` where the fast path does not apply (see module)."""
    got = read_topics(path, files, (topic,))
    return None if got is None else got[topic]


def read_topics(path: Path, files: Sequence[str], topics: Sequence[str]) -> dict[str, Messages] | None:
    """Each topic's messages, as ``read_topic``, in one pass over the files."""
    if not files or not all(f.endswith(".mcap") for f in files):
        return None
    raw: dict[str, list[bytes]] = {t: [] for t in topics}
    logs: dict[str, list[np.ndarray]] = {t: [] for t in topics}
    for name in files:
        got = _read_file(path / name, set(topics))
        if got is None:
            return None
        for topic, (file_raw, file_log) in got.items():
            file_logs = np.array(file_log, dtype=np.int64)
            if file_logs.size > 1 and np.any(np.diff(file_logs) < 0):
                order = np.argsort(file_logs, kind="stable")
                file_raw = [file_raw[i] for i in order.tolist()]
                file_logs = file_logs[order]
            raw[topic] += file_raw
            logs[topic].append(file_logs)
    return {t: (raw[t], np.concatenate(logs[t]) if logs[t] else np.empty(0, np.int64))
            for t in topics}


def _read_file(file: Path, topics: set[str]) -> dict[str, tuple[list[bytes], list[int]]] | None:
    from mcap.exceptions import McapError
    from mcap.reader import make_reader

    try:
        with file.open("rb") as fh:
            summary = make_reader(fh).get_summary()
            if summary is None or summary.statistics is None:
                return None  # the counts below check that every message was found
            topic_of = {c.id: c.topic for c in summary.channels.values() if c.topic in topics}
            ids = set(topic_of)
            channels_of: dict[str, list[int]] = {}
            for cid, topic in topic_of.items():
                channels_of.setdefault(topic, []).append(cid)
            chunks = sorted((c for c in summary.chunk_indexes
                             if ids & c.message_index_offsets.keys()
                             or not c.message_index_offsets),  # no message index: look inside
                            key=lambda c: c.chunk_start_offset)
            if any(c.compression not in ("", "zstd") for c in chunks):
                return None
            out: dict[str, tuple[list[bytes], list[int]]] = {t: ([], []) for t in topics}
            for c in chunks:
                fh.seek(c.chunk_start_offset)
                block = fh.read(c.chunk_length + c.message_index_length)
                records = _chunk_records(block[:c.chunk_length], c, file)
                index = _indexed(records, block, c, ids)
                if index is None:
                    index = _scan(records, ids, file)
                starts, ends, log, channel = index
                for topic, cids in channels_of.items():  # each topic's, in record order
                    mine = channel == cids[0] if len(cids) == 1 else np.isin(channel, cids)
                    raw, logs = out[topic]
                    # the payloads sliced in C (a map of slice objects), not a Python loop
                    raw += map(records.__getitem__, map(slice, starts[mine].tolist(),
                                                         ends[mine].tolist()))
                    logs += log[mine].tolist()
            counts = summary.statistics.channel_message_counts
            for topic in topics:  # messages outside chunks, or chunks the index leaves out
                if len(out[topic][0]) != sum(counts.get(i, 0) for i, t in topic_of.items()
                                             if t == topic):
                    return None
            return out
    except (McapError, struct.error, ValueError, KeyError) as exc:
        raise BagError(f"{file}: cannot read {', '.join(sorted(topics))} ({exc})") from None
    except OSError as exc:
        raise BagError(f"{file}: cannot read {', '.join(sorted(topics))} "
                       f"({exc.strerror or exc})") from None


def _chunk_records(record: bytes, index: Any, file: Path) -> bytes:
    """The uncompressed records of one Chunk record (as the file holds it), CRC checked."""
    op, _, _, _, size, crc = _CHUNK_FIXED.unpack_from(record, 0)
    pos = _CHUNK_FIXED.size
    n = int.from_bytes(record[pos:pos + 4], "little")
    compression = record[pos + 4:pos + 4 + n].decode()
    pos += 4 + n
    length = int.from_bytes(record[pos:pos + 8], "little")
    data = record[pos + 8:pos + 8 + length]
    if op != 0x06 or len(data) != length or compression != index.compression:
        raise BagError(f"{file}: the chunk at offset {index.chunk_start_offset} is not the "
                       "chunk its index names")
    if compression == "zstd":
        import zstandard

        try:
            data = zstandard.ZstdDecompressor().decompress(data, max_output_size=size)
        except zstandard.ZstdError as exc:
            raise BagError(f"{file}: the chunk at offset {index.chunk_start_offset} does not "
                           f"decompress ({exc})") from None
    if len(data) != size or (crc and zlib.crc32(data) != crc):
        raise BagError(f"{file}: the chunk at offset {index.chunk_start_offset} fails its "
                       "checksum")
    return data


_INDEX_ENTRY = np.dtype([("log", "<u8"), ("off", "<u8")])


def _indexed(records: bytes, block: bytes, c: Any, ids: set[int]
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None:
    """(payload starts, ends, log times, channels) of the chunk's messages of channels
    ``ids`` in record order, from the message indexes after the chunk (vectorised), checked
    against the records they point at; ``None`` where they are missing or do not match."""
    offs, log = [], []
    for cid in ids & c.message_index_offsets.keys():
        at = c.message_index_offsets[cid] - c.chunk_start_offset
        if not c.chunk_length <= at <= len(block) - 15:  # not among the chunk's indexes
            return None
        op, _, channel, size = struct.unpack_from("<BQHI", block, at)
        if op != 0x07 or channel != cid:
            return None
        e = np.frombuffer(block, dtype=_INDEX_ENTRY, count=size // 16, offset=at + 15)
        offs.append(e["off"])
        log.append(e["log"])
    if not offs:
        return None
    off, t = np.concatenate(offs).astype(np.int64), np.concatenate(log).astype(np.int64)
    order = np.argsort(off, kind="stable")  # record order, as the file holds them
    off, t = off[order], t[order]
    buf = np.frombuffer(records, dtype=np.uint8)
    if off.size and (off.min() < 0 or off.max() + _MESSAGE_HEAD.size > buf.size):
        return None
    head = buf[off[:, None] + np.arange(_MESSAGE_HEAD.size)]
    length = head[:, 1:9].copy().view("<u8")[:, 0].astype(np.int64)
    channel = head[:, 9:11].copy().view("<u2")[:, 0]
    stamp = head[:, 15:23].copy().view("<u8")[:, 0].astype(np.int64)
    ends = off + 9 + length
    if (np.any(head[:, 0] != _OP_MESSAGE) or np.any(stamp != t) or np.any(ends > buf.size)
            or not np.isin(channel, list(ids)).all()):
        return None
    return off + _MESSAGE_HEAD.size, ends, t, channel


def _scan(records: bytes, ids: set[int], file: Path
          ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``_indexed``'s arrays by walking the chunk's records (one ``struct`` call each)."""
    found: list[tuple[int, int, int, int]] = []
    pos, end = 0, len(records)
    head, rec = _MESSAGE_HEAD, _RECORD_HEAD
    while pos < end:
        op, length = rec.unpack_from(records, pos)
        nxt = pos + 9 + length
        if nxt > end:
            raise BagError(f"{file}: a record runs past the end of its chunk")
        if op == _OP_MESSAGE:
            _, _, channel, _, log, _ = head.unpack_from(records, pos)
            if channel in ids:
                found.append((pos + head.size, nxt, log, channel))
        pos = nxt
    arr = np.array(found, dtype=np.int64).reshape(-1, 4)
    return arr[:, 0], arr[:, 1], arr[:, 2], arr[:, 3]
