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

import time
from collections import Counter
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import __version__
from .errors import BagError
from .mcapfile import McapFile
from .metadata import RELIABLE, Qos, TopicInfo, bag_info_dict, dump_info, qos_yaml, write_metadata_yaml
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
    ) -> None:
        self.dir = Path(path)
        if compression not in ("", "zstd"):
            raise BagError(f"compression must be '' or 'zstd', got {compression!r}")
        if self.dir.exists():
            raise BagError(f"{self.dir}: exists; refusing to overwrite a bag")
        try:
            self.dir.mkdir(parents=True)
            self.file_name = f"{self.dir.name}_0.mcap"
            self._fh = open(self.dir / self.file_name, "wb")  # noqa: SIM115 - closed in close()
        except OSError as exc:
            raise BagError(f"{self.dir}: cannot create the bag ({exc.strerror})") from None
        self.custom_data = dict(custom_data or {})
        self.compression = compression
        self.chunk_period_ns = int(chunk_period_s * 1e9)
        self.chunk_period_s = chunk_period_s
        self.metadata_period_s = metadata_period_s
        self._clock = clock
        self._mcap = McapFile(self._fh, "ros2", f"powertrain_sim/{__version__}", compression)
        self.topics: dict[str, TopicInfo] = {}
        self._channels: dict[str, int] = {}
        schemas: dict[str, int] = {}
        for t in topics:
            info = TopicInfo(t.name, t.type, t.qos, type_hash(t.type))
            if t.type not in schemas:
                schemas[t.type] = self._mcap.add_schema(
                    t.type, "ros2msg", schema_text(t.type).encode())
            self._channels[t.name] = self._mcap.add_channel(
                t.name, "cdr", schemas[t.type],
                {"offered_qos_profiles": qos_yaml(t.qos), "topic_type_hash": info.type_hash})
            self.topics[t.name] = info
        self.counts = dict.fromkeys(self.topics, 0)
        self.start_ns: int | None = None
        self.end_ns = 0
        self.dropped = 0
        self.error: str | None = None
        self._chunk_start_ns: int | None = None
        self._chunk_wall = self._meta_wall = clock()
        self._closed = False
        self._guard(self._write_rosbag2_record)
        # header, schemas, channels on disk now: a recorder killed before its first chunk
        # leaves a bag that ``recover`` turns into a valid, empty one
        self._guard(self._fh.flush)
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
        try:
            i = 0
            while i < n:  # cut the batch where a chunk reaches its log-time span
                if self._chunk_start_ns is None:
                    self._chunk_start_ns = int(logs[i])
                limit = self._chunk_start_ns + self.chunk_period_ns
                j = i + int(np.searchsorted(horizon[i:], limit, side="left"))
                if j == i:
                    self._mcap.flush_chunk()
                    self._chunk_start_ns = None
                    continue
                self._mcap.add_messages(ids[i:j], logs[i:j], pubs[i:j], data[i:j])
                i = j
        except OSError as exc:
            self._fail(exc, n)
            return
        for name, count in Counter(names).items():
            self.counts[name] += count
        first, last = int(logs.min()), int(logs.max())
        self.start_ns = first if self.start_ns is None else min(self.start_ns, first)
        self.end_ns = max(self.end_ns, last)
        self._periodic()

    def flush(self) -> None:
        """Close the open chunk now (the caller knows a natural boundary)."""
        self._guard(self._mcap.flush_chunk)
        self._chunk_start_ns = None

    def _periodic(self) -> None:
        now = self._clock()
        if now - self._chunk_wall >= self.chunk_period_s:
            self._chunk_wall = now
            self._guard(self._mcap.flush_chunk)
            self._chunk_start_ns = None
        if now - self._meta_wall >= self.metadata_period_s:
            self._meta_wall = now
            self._guard(self._write_metadata)

    # --- closing ------------------------------------------------------------------------
    def close(self) -> None:
        """Finish the MCAP (summary, indexes, final ``rosbag2`` record) and metadata.yaml."""
        if self._closed:
            return
        self._closed = True
        if self.error is None:
            self._guard(self._write_rosbag2_record)
            self._guard(self._mcap.finish)
        try:
            self._fh.close()
        except OSError as exc:
            self._fail(exc, 0)
        self._guard(self._write_metadata)

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # --- helpers ------------------------------------------------------------------------
    def _info(self) -> dict:
        start = self.start_ns if self.start_ns is not None else 0
        return bag_info_dict(list(self.topics.values()), self.counts, start, self.end_ns,
                             self.file_name, self.compression, self.custom_data)

    def _write_rosbag2_record(self) -> None:
        """The MCAP metadata record rosbag2 writes at open and at close."""
        self._mcap.add_metadata("rosbag2", {"serialized_metadata": dump_info(self._info())})

    def _write_metadata(self) -> None:
        write_metadata_yaml(self.dir, self._info())

    def _guard(self, fn: Callable[[], object]) -> None:
        if self.error is not None:
            return
        try:
            fn()
        except OSError as exc:
            self._fail(exc, 0)

    def _fail(self, exc: OSError, lost: int) -> None:
        if self.error is None:
            self.error = f"{self.dir}: writing stopped ({exc.strerror or exc})"
        self.dropped += lost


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
