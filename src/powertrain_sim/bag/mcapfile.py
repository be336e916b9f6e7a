"""A chunked MCAP writer with a vectorised message path.

mcap-python's ``Writer`` spends ~5 us per message in Python, which alone caps bag-in/
bag-out estimation at ~20x real time for seven topics at 1 kHz. This writer keeps the
library's record classes (``mcap.records``) for every record it writes one at a time
(header, schemas, channels, metadata, chunks, indexes, statistics, summary, footer) and
builds only the bulk records -- Message and MessageIndex, fixed layouts in the MCAP
spec -- as numpy structured arrays. The file layout is the library's: magic, header,
schemas and channels (here before the first chunk, so a truncated file keeps them),
metadata, chunks each followed by its message indexes, data end, summary (schemas,
channels, statistics, chunk indexes, metadata indexes), summary offsets, footer, magic.
"""

from __future__ import annotations

import struct
import zlib
from collections import defaultdict
from collections.abc import Sequence
from itertools import chain
from typing import IO, Any

import numpy as np
from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (
    Channel,
    Chunk,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    McapRecord,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)

MAGIC = b"\x89MCAP0\r\n"
_MESSAGE = np.dtype([("op", "u1"), ("len", "<u8"), ("ch", "<u2"), ("seq", "<u4"),
                     ("log", "<u8"), ("pub", "<u8")])  # packed: 31 bytes
_INDEX_ENTRY = np.dtype([("log", "<u8"), ("off", "<u8")])


class McapFile:
    """Write an MCAP file to ``fh``; messages go to the open chunk until ``flush_chunk``."""

    def __init__(self, fh: IO[bytes], profile: str, library: str, compression: str = "") -> None:
        if compression not in ("", "zstd"):
            raise ValueError(f"unsupported chunk compression {compression!r}")
        self._fh = fh
        self._compression = compression
        self._schemas: dict[int, Schema] = {}
        self._channels: dict[int, Channel] = {}
        # the summary's chunk indexes, serialised as each chunk is booked: ~150 bytes a
        # chunk instead of ~1.5 kB as record objects (36,000 chunks an hour live)
        self._chunk_indexes = bytearray()
        self._metadata_indexes: list[MetadataIndex] = []
        self._counts: dict[int, int] = defaultdict(int)
        self._start: int | None = None  # log times of the first and last message written
        self._end: int | None = None
        self._chunk_count = 0
        self._pending: list[tuple[np.ndarray, bytes]] = []  # (headers, records) per batch
        self._zstd: Any = None
        #: where the file ends when the OS has everything written so far: what a failed
        #: write is cut back to (``salvage``)
        self.durable = 0
        self._write_raw(MAGIC)
        self._write_record(Header(profile, library))

    # --- one-off records ------------------------------------------------------------------
    def add_schema(self, name: str, encoding: str, data: bytes) -> int:
        sid = len(self._schemas) + 1
        self._schemas[sid] = Schema(id=sid, name=name, encoding=encoding, data=data)
        self._write_record(self._schemas[sid])
        return sid

    def add_channel(self, topic: str, encoding: str, schema_id: int, metadata: dict[str, str]) -> int:
        cid = len(self._channels) + 1
        self._channels[cid] = Channel(id=cid, topic=topic, message_encoding=encoding,
                                      schema_id=schema_id, metadata=metadata)
        self._write_record(self._channels[cid])
        return cid

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        """A metadata record between chunks (the open chunk is closed first)."""
        self.flush_chunk()
        start = self._offset
        self._write_record(Metadata(name=name, metadata=data))
        self.sync()
        self._metadata_indexes.append(MetadataIndex(offset=start, length=self._offset - start, name=name))

    # --- messages -------------------------------------------------------------------------
    def add_messages(self, channel_ids: np.ndarray, log_ns: np.ndarray, publish_ns: np.ndarray,
                     data: Sequence[bytes] | np.ndarray) -> None:
        """Messages to the open chunk; ``data`` a list of payloads, or the rows of one (m, size)
        uint8 array (equal-size payloads: the records are then built in one numpy pass)."""
        n = len(data)
        if n == 0:
            return
        if not isinstance(data, np.ndarray) and n > 1:
            size = len(data[0])
            if min(map(len, data)) == size == max(map(len, data)):  # a copied input: one array
                data = np.frombuffer(b"".join(data), dtype=np.uint8).reshape(n, size)
        head = np.zeros(n, dtype=_MESSAGE)
        head["op"] = Opcode.MESSAGE
        if isinstance(data, np.ndarray):
            head["len"] = 22 + data.shape[1]
        else:
            head["len"] = 22 + np.fromiter(map(len, data), dtype=np.uint64, count=n)
        head["ch"], head["log"], head["pub"] = channel_ids, log_ns, publish_ns
        if isinstance(data, np.ndarray):
            rec = np.empty((n, _MESSAGE.itemsize + data.shape[1]), dtype=np.uint8)
            rec[:, : _MESSAGE.itemsize] = head.view(np.uint8).reshape(n, _MESSAGE.itemsize)
            rec[:, _MESSAGE.itemsize:] = data
            self._pending.append((head, rec.tobytes()))
        else:
            hb = head.tobytes()
            size = _MESSAGE.itemsize
            self._pending.append((head, b"".join(chain.from_iterable(
                (hb[i * size:(i + 1) * size], d) for i, d in enumerate(data)))))

    def flush_chunk(self) -> None:
        """Close the open chunk: write it and its message indexes, hand it to the OS.

        Built first, written with one ``write`` call and handed to the OS, then booked
        (pending cleared, chunk index, counts, times): an exception between the write and
        the booking (a KeyboardInterrupt where no ``interrupt`` handler is installed, a
        full disk) leaves a chunk that the summary does not list, a valid file; never
        offsets that point elsewhere. A write error leaves the chunk pending.
        """
        if not self._pending:
            return
        # as bytes: concatenating a thousand structured arrays costs ~10 ms in dtype promotion
        head = np.concatenate([h.view(np.uint8) for h, _ in self._pending]).view(_MESSAGE)
        body = b"".join(b for _, b in self._pending)
        offsets = np.concatenate([[0], np.cumsum(head["len"] + 9)[:-1]]).astype(np.uint64)
        t0, t1 = int(head["log"].min()), int(head["log"].max())
        packed = body
        if self._compression == "zstd":
            if self._zstd is None:
                import zstandard

                self._zstd = zstandard.ZstdCompressor()
            packed = self._zstd.compress(body)
        b = RecordBuilder()
        Chunk(compression=self._compression, data=packed, message_start_time=t0,
              message_end_time=t1, uncompressed_crc=zlib.crc32(body),
              uncompressed_size=len(body)).write(b)
        chunk_record = b.end()
        chunk_start = self._offset
        index_start = chunk_start + len(chunk_record)
        index_offsets: dict[int, int] = {}
        counts: dict[int, int] = {}
        pieces: list[bytes] = []
        for cid in np.flatnonzero(np.bincount(head["ch"])).tolist():  # sorted, as np.unique
            sel = head["ch"] == cid
            entries = np.zeros(int(sel.sum()), dtype=_INDEX_ENTRY)
            entries["log"], entries["off"] = head["log"][sel], offsets[sel]
            payload = struct.pack("<HI", cid, entries.nbytes) + entries.tobytes()
            index_offsets[cid] = index_start + sum(len(p) for p in pieces)
            pieces.append(struct.pack("<BQ", Opcode.MESSAGE_INDEX, len(payload)) + payload)
            counts[cid] = entries.size
        indexes = b"".join(pieces)
        self._write_raw(chunk_record + indexes)
        self.sync()
        self._pending = []
        ci = RecordBuilder()
        ChunkIndex(
            message_start_time=t0, message_end_time=t1, chunk_start_offset=chunk_start,
            chunk_length=len(chunk_record), message_index_offsets=index_offsets,
            message_index_length=len(indexes), compression=self._compression,
            compressed_size=len(packed), uncompressed_size=len(body)).write(ci)
        self._chunk_indexes += ci.end()
        for cid, n in counts.items():
            self._counts[cid] += n
        self._start = t0 if self._start is None else min(self._start, t0)
        self._end = t1 if self._end is None else max(self._end, t1)
        self._chunk_count += 1

    @property
    def channel_counts(self) -> dict[int, int]:
        """Messages in the booked chunks, by channel id."""
        return dict(self._counts)

    @property
    def message_count(self) -> int:
        """Messages in the booked chunks."""
        return sum(self._counts.values())

    def sync(self) -> None:
        """Hand what is written to the OS; ``durable`` moves up to it."""
        self._fh.flush()
        self.durable = self._offset

    def salvage(self, fh: IO[bytes]) -> None:
        """After a failed write: go on in ``fh`` (the same file, reopened), cut back to the
        last ``durable`` end, with the failed chunk dropped; ``finish`` then closes it as a
        valid file holding everything booked."""
        self._fh = fh
        fh.truncate(self.durable)
        fh.seek(self.durable)
        self._pending = []

    # --- end ------------------------------------------------------------------------------
    def finish(self) -> None:
        self.flush_chunk()
        self._write_record(DataEnd(data_section_crc=0))
        summary_start = self._offset
        b = RecordBuilder()
        offsets = []
        groups: list[tuple[int, bytes | list[Any]]] = [
            (Opcode.SCHEMA, list(self._schemas.values())),
            (Opcode.CHANNEL, list(self._channels.values())),
            (Opcode.STATISTICS, [Statistics(
                message_count=sum(self._counts.values()), schema_count=len(self._schemas),
                channel_count=len(self._channels), attachment_count=0,
                metadata_count=len(self._metadata_indexes), chunk_count=self._chunk_count,
                message_start_time=self._start or 0, message_end_time=self._end or 0,
                channel_message_counts=dict(self._counts))]),
            (Opcode.CHUNK_INDEX, bytes(self._chunk_indexes)),
            (Opcode.METADATA_INDEX, self._metadata_indexes),
        ]
        parts: list[bytes] = []
        size = 0
        for opcode, records in groups:
            if isinstance(records, bytes):
                part = records
            else:
                for r in records:
                    r.write(b)
                part = b.end()
            if part:  # the spec: a summary offset for each group present
                offsets.append(SummaryOffset(group_opcode=opcode, group_start=summary_start + size,
                                             group_length=len(part)))
            parts.append(part)
            size += len(part)
        offset_start = summary_start + size
        for o in offsets:
            o.write(b)
        summary = b"".join(parts) + b.end()
        crc = zlib.crc32(summary)
        crc = zlib.crc32(struct.pack("<BQQQ", Opcode.FOOTER, 20, summary_start, offset_start), crc)
        self._write_raw(summary)
        self._write_record(Footer(summary_start=summary_start, summary_offset_start=offset_start,
                                  summary_crc=crc))
        self._write_raw(MAGIC)
        self.sync()

    # --- helpers --------------------------------------------------------------------------
    def _write_record(self, record: McapRecord) -> None:
        b = RecordBuilder()
        record.write(b)
        self._write_raw(b.end())

    @property
    def _offset(self) -> int:
        # the file's own position, not a counter beside it: nothing can leave the two apart
        return self._fh.tell()

    def _write_raw(self, data: bytes) -> None:
        self._fh.write(data)
