"""A rosbag2 (Jazzy, MCAP storage) bag writer that survives crashes.

The bag is a directory ``NAME/`` holding ``NAME_0.mcap`` and ``metadata.yaml``, as
``ros2 bag record -s mcap`` writes it: profile ``ros2``, one ``ros2msg`` schema per type,
``cdr`` channels with ``offered_qos_profiles`` and ``topic_type_hash`` metadata, the
``rosbag2`` metadata record at open and at close, chunks with message indexes, summary.

Crash tolerance: a chunk is closed and handed to the OS whenever it spans
``chunk_period_s`` of log time or of wall time, so a SIGKILL loses at most that much
(``bag recover`` rebuilds indexes and summary from the complete chunks);
``metadata.yaml`` is rewritten (atomically) every ``metadata_period_s`` of wall time.
An existing bag is never overwritten. A write error (disk full, path gone) is reported
once through ``error`` and the writer stops writing; callers keep running and the
messages it could not write are counted in ``dropped``.
"""

from __future__ import annotations

import contextlib
import time
from collections import Counter
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import __version__
from .errors import BagError
from .mcapfile import McapFile
from .metadata import (
    RELIABLE,
    FileInfo,
    Qos,
    TopicInfo,
    bag_info_dict,
    dump_info,
    qos_yaml,
    write_metadata_yaml,
)
from .schemas import schema_text, type_hash

__all__ = ["BagError", "BagWriter", "Topic", "WriteBatch"]  # BagError: the old import path


@dataclass(frozen=True)
class Topic:
    """A topic of the bag: its name, message type (``pkg/msg/Type``) and offered QoS."""

    name: str
    type: str  # pkg/msg/Type
    qos: Qos = RELIABLE


class BagWriter:
    """A rosbag2 bag (MCAP storage, metadata v9) written message by message or in blocks.

    ``BagWriter(path, topics)`` creates ``path/`` (never over an existing one) with
    ``path_0.mcap`` and ``metadata.yaml``; ``write``/``write_many`` add messages of the
    declared topics; ``close`` (or leaving a ``with`` block, also on an exception)
    finalises both. Write errors set ``error`` once and count what is lost in ``dropped``
    instead of raising. Exceptions: an exception between two writes is harmless, call
    ``close`` in a ``finally`` (``estimate`` does) and the bag is complete up to the last
    write; one inside a write (a KeyboardInterrupt where ``interrupt`` is not installed)
    can at worst leave the last chunk out of the summary, never a wrong offset (see
    ``McapFile.flush_chunk``). With ``interrupt`` installed, signals only set a flag, so
    nothing arrives inside a write at all.

    Splitting, as ``ros2 bag record --max-bag-size/--max-bag-duration``: a file is
    finalised and ``path_1.mcap`` (``_2``, ...) begun at the first chunk boundary where the
    file reaches ``max_file_bytes`` (it may exceed it by one chunk), and before the first
    message whose log time lies ``max_file_duration_s`` or more after the file's first; 0
    is no limit. Every file is complete on its own (schemas, channels, summary, footer);
    metadata.yaml lists them all. A write error finalises the open file as far as it got
    (cut back to its last complete chunk) when the disk lets it.
    """

    def __init__(
        self,
        path: str | Path,
        topics: Sequence[Topic],
        custom_data: Mapping[str, str] | None = None,
        compression: str = "",
        chunk_period_s: float = 0.5,
        metadata_period_s: float = 2.0,
        clock: Callable[[], float] = time.monotonic,
        max_file_bytes: int = 0,
        max_file_duration_s: float = 0.0,
    ) -> None:
        self.dir = Path(path)
        if compression not in ("", "zstd"):
            raise BagError(f"compression must be '' or 'zstd', got {compression!r}")
        if max_file_bytes < 0 or max_file_duration_s < 0:
            raise BagError("max_file_bytes and max_file_duration_s must be >= 0")
        if self.dir.exists():
            raise BagError(f"{self.dir}: exists; refusing to overwrite a bag")
        try:
            self.dir.mkdir(parents=True)
        except OSError as exc:
            raise BagError(f"{self.dir}: cannot create the bag ({exc.strerror})") from None
        self.custom_data = dict(custom_data or {})
        self.compression = compression
        self.chunk_period_ns = int(chunk_period_s * 1e9)
        self.chunk_period_s = chunk_period_s
        self.metadata_period_s = metadata_period_s
        self.max_file_bytes = int(max_file_bytes)
        self.max_file_duration_ns = int(max_file_duration_s * 1e9)
        self._clock = clock
        self.topics = {t.name: TopicInfo(t.name, t.type, t.qos, type_hash(t.type)) for t in topics}
        self._channels: dict[str, int] = {}
        self._topic_of: dict[int, str] = {}
        self._booked: Counter[str] = Counter()  # messages of the closed files, by topic
        self._closed_bytes = 0
        self.counts = dict.fromkeys(self.topics, 0)
        self.start_ns: int | None = None
        self.end_ns = 0
        self.dropped = 0
        self.error: str | None = None
        self.files: list[FileInfo] = []  # the closed files
        self._chunk_start_ns: int | None = None
        self._chunk_wall = self._meta_wall = clock()
        self._closed = False
        try:
            self._open_file()
        except OSError as exc:
            raise BagError(f"{self.dir}: cannot create the bag ({exc.strerror})") from None
        self._guard(self._write_metadata)

    def _open_file(self) -> None:
        """The next MCAP file: header, schemas, channels and the ``rosbag2`` record on disk
        now, so that a recorder killed before its first chunk leaves a file that
        ``recover`` turns into a valid, empty one."""
        self.file_name = f"{self.dir.name}_{len(self.files)}.mcap"
        self._fh = open(self.dir / self.file_name, "wb")  # noqa: SIM115 - closed in _close_file()
        self._file_start_ns: int | None = None
        self._file_end_ns = 0
        self._file_messages = 0
        self._file_open = True
        self._mcap = McapFile(self._fh, "ros2", f"powertrain_sim/{__version__}", self.compression)
        schemas: dict[str, int] = {}
        for t in self.topics.values():
            if t.type not in schemas:
                schemas[t.type] = self._mcap.add_schema(t.type, "ros2msg", schema_text(t.type).encode())
            self._channels[t.name] = self._mcap.add_channel(
                t.name, "cdr", schemas[t.type],
                {"offered_qos_profiles": qos_yaml(t.qos), "topic_type_hash": t.type_hash})
            self._topic_of[self._channels[t.name]] = t.name
        self._write_rosbag2_record()  # flushes

    def _close_file(self) -> None:
        """Finalise the open file (summary, footer) and book it."""
        if not self._file_open:
            return
        self._guard(self._write_rosbag2_record)
        self._guard(self._mcap.finish)
        if not self._file_open:  # a failure salvaged it
            return
        self._file_open = False
        try:
            self._fh.close()
        except OSError as exc:
            self._fail(exc, 0)
        self._book()

    def _book(self) -> None:
        self._closed_bytes += self._mcap.durable
        for cid, n in self._mcap.channel_counts.items():
            self._booked[self._topic_of[cid]] += n
        self.files.append(self._current())

    def _current(self) -> FileInfo:
        return FileInfo(self.file_name, self._file_start_ns or 0, self._file_end_ns,
                        self._file_messages)

    def _split(self) -> None:
        self._close_file()
        if self.error is None:
            try:
                self._open_file()
            except OSError as exc:
                self._fail(exc, 0)
            self._guard(self._write_metadata)

    # --- writing ------------------------------------------------------------------------
    def write(self, topic: str, log_time_ns: int, data: bytes, publish_time_ns: int | None = None) -> None:
        """One message (log and publish time in ns since the epoch); ~15 us a call, so a
        caller with many messages uses ``write_many`` or ``WriteBatch``."""
        self.write_many([topic], np.array([log_time_ns]), [data],
                        None if publish_time_ns is None else np.array([publish_time_ns]))

    def write_many(
        self,
        topics: Sequence[str],
        log_times_ns: np.ndarray,
        data: Sequence[bytes] | np.ndarray,
        publish_times_ns: np.ndarray | None = None,
    ) -> None:
        """Messages in the order given (``topics`` one name per message, or one for all);
        ``data`` a list of payloads or the rows of an (m, size) uint8 array."""
        n = len(data)
        if n == 0:
            return
        if self.error is not None or self._closed:
            self.dropped += n
            return
        names = list(topics) if len(topics) == n else [topics[0]] * n
        try:
            ids = np.array([self._channels[name] for name in names] if len(topics) == n
                           else [self._channels[names[0]]] * n, dtype=np.uint16)
        except KeyError as exc:
            raise BagError(f"topic {exc.args[0]} was not declared for this bag") from None
        logs = np.asarray(log_times_ns, dtype=np.int64)
        pubs = logs if publish_times_ns is None else np.asarray(publish_times_ns, dtype=np.int64)
        horizon = np.maximum.accumulate(logs)
        i = 0
        try:
            while i < n:  # cut the batch where a chunk reaches its log-time span, or a file its
                if self._chunk_start_ns is None:
                    self._chunk_start_ns = int(logs[i])
                if self._file_start_ns is None:
                    self._file_start_ns = int(logs[i])
                limit = self._chunk_start_ns + self.chunk_period_ns
                split_at = (self._file_start_ns + self.max_file_duration_ns
                            if self.max_file_duration_ns else None)
                if split_at is not None:
                    limit = min(limit, split_at)
                j = i + int(np.searchsorted(horizon[i:], limit, side="left"))
                if j == i:
                    if split_at is not None and horizon[i] >= split_at and self._file_messages:
                        self._mcap.flush_chunk()
                        self._split()
                        if self.error is not None:
                            break
                    else:
                        self._end_chunk()
                    self._chunk_start_ns = None
                    continue
                self._mcap.add_messages(ids[i:j], logs[i:j], pubs[i:j], data[i:j])
                self._file_messages += j - i
                self._file_end_ns = max(self._file_end_ns, int(horizon[j - 1]))
                i = j
        except OSError as exc:
            self._fail(exc, n - i)
            return
        if self.error is not None:
            self.dropped += n - i
            return
        for name, count in Counter(names).items():
            self.counts[name] += count
        first, last = int(logs.min()), int(logs.max())
        self.start_ns = first if self.start_ns is None else min(self.start_ns, first)
        self.end_ns = max(self.end_ns, last)
        self._periodic()

    def _end_chunk(self) -> None:
        """Close the open chunk; begin the next file if this one is full."""
        self._mcap.flush_chunk()
        if self.max_file_bytes and self._mcap.durable >= self.max_file_bytes and self._file_messages:
            self._split()

    def flush(self) -> None:
        """Close the open chunk now (the caller knows a natural boundary)."""
        if not self._closed:
            self._guard(self._end_chunk)
        self._chunk_start_ns = None

    def tick(self) -> None:
        """What the wall clock asks for between writes: the open chunk closed once it is
        ``chunk_period_s`` old, metadata.yaml rewritten every ``metadata_period_s`` (a
        caller whose messages stopped coming calls this now and then)."""
        if not self._closed:
            self._periodic()

    def _periodic(self) -> None:
        now = self._clock()
        if now - self._chunk_wall >= self.chunk_period_s:
            self._chunk_wall = now
            self._guard(self._end_chunk)
            self._chunk_start_ns = None
        if now - self._meta_wall >= self.metadata_period_s:
            self._meta_wall = now
            self._guard(self._write_metadata)

    # --- closing ------------------------------------------------------------------------
    def close(self) -> None:
        """Finish the open MCAP (summary, indexes, final ``rosbag2`` record) and metadata.yaml."""
        if self._closed:
            return
        self._closed = True
        self._close_file()
        self._guard(self._write_metadata, always=True)

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def bytes_written(self) -> int:
        """Bytes of the bag's MCAP files on disk so far."""
        return self._closed_bytes + (self._mcap.durable if self._file_open else 0)

    # --- helpers ------------------------------------------------------------------------
    def _info(self) -> dict:
        start = self.start_ns if self.start_ns is not None else 0
        files = self.files + ([self._current()] if self._file_open else [])
        return bag_info_dict(list(self.topics.values()), self.counts, start, self.end_ns,
                             files, "", self.custom_data)

    def _write_rosbag2_record(self) -> None:
        """The MCAP metadata record rosbag2 writes at open and at close."""
        self._mcap.add_metadata("rosbag2", {"serialized_metadata": dump_info(self._info())})

    def _write_metadata(self) -> None:
        write_metadata_yaml(self.dir, self._info())

    def _guard(self, fn: Callable[[], object], always: bool = False) -> None:
        if self.error is not None and not always:
            return
        try:
            fn()
        except OSError as exc:
            self._fail(exc, 0)

    def _fail(self, exc: OSError, lost: int) -> None:
        self.dropped += lost
        if self.error is not None:
            return
        self.error = f"{self.dir}: writing stopped ({exc.strerror or exc})"
        if self._file_open:
            self._salvage()

    def _salvage(self) -> None:
        """The open file cut back to its last complete chunk and finalised, if the disk
        lets it; else cut back and left for ``bag recover``. The counts follow the file."""
        self.dropped += self._file_messages - self._mcap.message_count
        self._file_messages = self._mcap.message_count
        self._file_open = False
        with contextlib.suppress(OSError):  # the buffer that failed: dropped with the chunk
            self._fh.close()
        try:
            with open(self.dir / self.file_name, "r+b") as fh:
                self._mcap.salvage(fh)
                try:
                    self._write_rosbag2_record()
                    self._mcap.finish()
                except OSError:
                    fh.truncate(self._mcap.durable)
        except OSError:
            pass
        self._book()
        self.counts = {name: self._booked[name] for name in self.topics}
        with contextlib.suppress(OSError):  # close() tries again
            self._write_metadata()


class WriteBatch:
    """``BagWriter.write_many`` calls gathered into one every ``max_messages``: for a caller
    that writes a few messages at a time (the live node, one sample), as a call costs
    ~20 us whatever it holds. Nothing is lost to a crash that the open chunk would not have
    lost too (it reaches the disk only when it closes); ``flush`` before closing the writer.
    """

    def __init__(self, writer: BagWriter, max_messages: int = 512) -> None:
        self.writer = writer
        self.max_messages = max_messages
        self._topics: list[str] = []
        self._log_ns: list[int] = []
        self._data: list[bytes] = []

    def add(self, topics: Sequence[str], log_times_ns: Sequence[int] | np.ndarray,
            data: Sequence[bytes]) -> None:
        """Messages in order: one topic name per message."""
        self._topics.extend(topics)
        self._log_ns.extend(np.asarray(log_times_ns, dtype=np.int64).tolist())
        self._data.extend(data)
        if len(self._data) >= self.max_messages:
            self.flush()

    def flush(self) -> None:
        """Hand the gathered messages to the writer (before closing it, or at a boundary)."""
        if self._data:
            topics, log_ns, data = self._topics, self._log_ns, self._data
            self._topics, self._log_ns, self._data = [], [], []
            self.writer.write_many(topics, np.array(log_ns, dtype=np.int64), data)
