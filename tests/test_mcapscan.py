"""``bag/mcapscan.py``, read_flywheel's fast path, against rosbags' reader (the independent
reference): the same payloads, log times and order on bags of three writers, split files,
interleaved topics, log times out of order, zstd; where it does not apply it says so
(None) and rosbags reads; a corrupt chunk is one line."""

from __future__ import annotations

import shutil
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from mcap.reader import make_reader

from powertrain_sim.bag import BagError, BagWriter, Topic, read_flywheel
from powertrain_sim.bag.cdr import JointStateLayout
from powertrain_sim.bag.mcapscan import read_topic, read_topics
from powertrain_sim.bag.reader import bag_files, open_bag, read_metadata

from .conftest import ROOT
from .test_bag_io import _foreign_bag

JS = "sensor_msgs/msg/JointState"


def _rosbags(bag: Path, topic: str) -> tuple[list[bytes], list[int]]:
    with open_bag(bag) as reader:
        conns = [c for c in reader.connections if c.topic == topic]
        got = [(bytes(d), t) for _, t, d in reader.messages(connections=conns)]
    return [d for d, _ in got], [t for _, t in got]


def _fast(bag: Path, topic: str) -> tuple[list[bytes], np.ndarray] | None:
    return read_topic(bag, bag_files(read_metadata(bag)), topic)


def _assert_same(bag: Path) -> int:
    with open_bag(bag) as reader:
        topics = sorted({c.topic for c in reader.connections})
    together = read_topics(bag, bag_files(read_metadata(bag)), topics)  # one pass
    assert together is not None
    n = 0
    for topic in topics:
        fast = _fast(bag, topic)
        assert fast is not None, topic
        raw, logs = _rosbags(bag, topic)
        assert fast[0] == raw and together[topic][0] == raw, topic
        assert fast[1].tolist() == logs and together[topic][1].tolist() == logs, topic
        n += len(raw)
    return n


def _shuffled_bag(path: Path, compression: str, split_s: float = 0.0) -> None:
    """Two JointState topics interleaved, log times out of order within and across chunks
    (and equal ones), several chunks, optionally split into files by duration."""
    lay = JointStateLayout.build(("flywheel",))
    rng = np.random.default_rng(7)
    n = 3000
    t = 10**9 + np.arange(n, dtype=np.int64) * 1_000_000
    t = t + rng.integers(-30, 30, n) * 1_000_000  # out of order by up to 30 ms
    t[100:110] = t[100]  # equal log times
    data = lay.encode(t, np.zeros((n, 1)), rng.normal(size=(n, 1)), np.zeros((n, 1)))
    topics = np.where(rng.random(n) < 0.5, "/flywheel/joint_states", "/clutch_hub/joint_states")
    with BagWriter(path, [Topic("/flywheel/joint_states", JS), Topic("/clutch_hub/joint_states", JS)],
                   compression=compression, chunk_period_s=0.2,
                   max_file_duration_s=split_s) as w:
        for a in range(0, n, 250):
            w.write_many(topics[a:a + 250].tolist(), t[a:a + 250], data[a:a + 250])


@pytest.mark.parametrize("name", ["startup_demo", "truth_a"])
def test_bundled_bags_as_rosbags_reads_them(name: str) -> None:
    assert _assert_same(ROOT / "bags" / name) > 1000


@pytest.mark.parametrize(("compression", "split_s"), [("", 0.0), ("zstd", 0.0), ("", 0.7)])
def test_interleaved_out_of_order_split(tmp_path: Path, compression: str, split_s: float) -> None:
    bag = tmp_path / "bag"
    _shuffled_bag(bag, compression, split_s)
    assert len(bag_files(read_metadata(bag))) == (1 if not split_s else 5)
    assert _assert_same(bag) == 3000


def test_rosbags_written_mcap(tmp_path: Path) -> None:
    bag = tmp_path / "foreign"
    _foreign_bag(bag, "mcap")
    assert _assert_same(bag) == 500


def test_chunks_without_message_indexes_walked(tmp_path: Path) -> None:
    """The mcap library's writer without message indexes: each chunk's records are walked.
    (rosbags finds no messages of the second topic in such a file: the reference is
    rosbags on the file before the rewrite, whose messages the rewrite keeps in order.)"""
    from mcap.writer import CompressionType, IndexType

    bag, before = tmp_path / "bag", tmp_path / "before"
    _shuffled_bag(before, "")
    shutil.copytree(before, bag)
    _rewrite(next(bag.glob("*.mcap")), CompressionType.ZSTD, IndexType.CHUNK)
    for topic in ("/flywheel/joint_states", "/clutch_hub/joint_states"):
        fast = _fast(bag, topic)
        raw, logs = _rosbags(before, topic)
        assert fast is not None and len(raw) > 1000
        assert fast[1].tolist() == logs and fast[0] == raw


def test_where_it_does_not_apply_rosbags_reads(tmp_path: Path) -> None:
    from mcap.writer import CompressionType, IndexType

    bag = tmp_path / "sqlite"
    _foreign_bag(bag, "sqlite3")
    assert read_topic(bag, bag_files(read_metadata(bag)), "/flywheel/joint_states") is None
    assert read_flywheel(bag).stamps_ns.size == 500
    for name, how in (("lz4", (CompressionType.LZ4, IndexType.ALL)),  # not decompressed here
                      ("unchunked", (CompressionType.NONE, IndexType.ALL, False))):
        other = tmp_path / name
        _foreign_bag(other, "mcap")
        _rewrite(next(other.glob("*.mcap")), *how)
        assert _fast(other, "/flywheel/joint_states") is None, name
        src = read_flywheel(other)
        assert src.stamps_ns.size == 500 and src.omega0[-1] == 549.0


def _rewrite(mcap: Path, compression: object, index_types: object, chunked: bool = True) -> None:
    """The same file, rewritten by the mcap library's writer."""
    from mcap.writer import Writer

    with mcap.open("rb") as fh:
        reader = make_reader(fh)
        summary = reader.get_summary()
        assert summary is not None
        msgs = list(reader.iter_messages())
    out = mcap.with_suffix(".tmp")
    with out.open("wb") as fh:
        w = Writer(fh, compression=compression, index_types=index_types,  # type: ignore[arg-type]
                   use_chunking=chunked, chunk_size=20_000)
        w.start("ros2", "test")
        ids = {}
        for sid, s in summary.schemas.items():
            ids[sid] = w.register_schema(s.name, s.encoding, s.data)
        chans = {c.id: w.register_channel(c.topic, c.message_encoding, ids[c.schema_id], c.metadata)
                 for c in summary.channels.values()}
        for _, ch, m in msgs:
            w.add_message(chans[ch.id], m.log_time, m.data, m.publish_time, m.sequence)
        w.finish()
    out.replace(mcap)


def _flip(bag: Path, where: Callable[[Any], int], bits: int) -> Path:
    """XOR ``bits`` into the byte of the bag's MCAP file at ``where(summary)``."""
    mcap = next(bag.glob("*.mcap"))
    with mcap.open("rb") as fh:
        summary = make_reader(fh).get_summary()
        assert summary is not None
    data = bytearray(mcap.read_bytes())
    data[where(summary)] ^= bits
    mcap.write_bytes(bytes(data))
    return mcap


def test_corrupt_chunk_is_one_line(tmp_path: Path) -> None:
    bag = tmp_path / "bag"
    _shuffled_bag(bag, "")
    mcap = _flip(bag, lambda s: (s.chunk_indexes[1].chunk_start_offset  # inside a payload
                                 + s.chunk_indexes[1].chunk_length - 20), 0xFF)
    with pytest.raises(BagError, match="checksum") as err:
        read_flywheel(bag, "/flywheel/joint_states")
    assert "\n" not in str(err.value) and str(mcap) in str(err.value)


def test_message_index_that_disagrees_is_not_trusted(tmp_path: Path) -> None:
    """A message index entry whose log time is not its record's: that chunk is walked."""
    bag = tmp_path / "bag"
    _shuffled_bag(bag, "")
    # the first entry's log time, off by 1 ns
    _flip(bag, lambda s: next(iter(s.chunk_indexes[2].message_index_offsets.values())) + 15, 0x01)
    assert _assert_same(bag) == 3000
