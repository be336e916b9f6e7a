"""The live recording's own process (bag/recorder.py): what goes in comes out, the
caller's thread never blocks, and neither process's death costs a bag."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader

from powertrain_sim.bag import BagError, BagWriter, Topic, bag_summary
from powertrain_sim.bag.reader import check_finalised, read_metadata
from powertrain_sim.bag.recorder import Recorder

TOPICS = [Topic("/a", "std_msgs/msg/Float64"), Topic("/b", "sensor_msgs/msg/JointState")]
T0 = 1_767_225_600_000_000_000


def _feed(n: int) -> tuple[list[str], np.ndarray, list[bytes]]:
    rng = np.random.default_rng(1)
    topics = ["/a" if k % 3 else "/b" for k in range(n)]
    logs = T0 + np.arange(n, dtype=np.int64) * 333_333 + rng.integers(0, 1000, n)
    data = [rng.bytes(int(rng.integers(0, 200))) for _ in range(n)]  # empty payloads too
    return topics, logs, data


def _messages(bag: Path) -> list[tuple[str, int, int, bytes]]:
    out = []
    for mcap in sorted(bag.glob("*.mcap")):
        with open(mcap, "rb") as fh:
            out += [(c.topic, m.log_time, m.publish_time, m.data)
                    for _, c, m in make_reader(fh).iter_messages(log_time_order=False)]
    return out


def test_the_recorded_bag_holds_what_a_writer_in_process_writes(tmp_path: Path) -> None:
    """Messages added a few at a time (settled, flushed, closed) come out of the bag in
    order, byte for byte, as ``BagWriter`` writes the same messages; custom_data set before
    the close is in the bag; the counts follow."""
    topics, logs, data = _feed(3000)
    rec = Recorder(tmp_path / "remote", TOPICS, custom_data={"k": "1"}, chunk_period_s=0.05,
                   max_messages=256)
    for i in range(0, 3000, 7):
        rec.add(topics[i:i + 7], logs[i:i + 7], data[i:i + 7])
        rec.settle()
        if i % 700 == 0:
            rec.flush()
    rec.custom_data["late"] = "2"
    rec.close()
    with BagWriter(tmp_path / "local", TOPICS) as w:
        w.write_many(topics, logs, data)
    assert rec.error is None and rec.dropped == 0 and rec.bytes_written > 0
    assert _messages(tmp_path / "remote") == _messages(tmp_path / "local")
    info = bag_summary(tmp_path / "remote")
    assert info["messages"] == 3000 and info["custom_data"] == {"k": "1", "late": "2"}


def test_a_bag_that_cannot_be_created_is_one_line(tmp_path: Path) -> None:
    (tmp_path / "taken").mkdir()
    with pytest.raises(BagError, match="exists; refusing to overwrite"):
        Recorder(tmp_path / "taken", TOPICS)
    with pytest.raises(BagError, match="cannot create the bag"):
        Recorder(Path("/proc/no/such/bag"), TOPICS)
    rec = Recorder(tmp_path / "ok", TOPICS)
    with pytest.raises(BagError, match="/c was not declared"):
        rec.add(["/c"], [T0], [b""])
    rec.close()


def test_settle_never_blocks_and_a_full_backlog_is_counted(tmp_path: Path) -> None:
    """The process stopped (SIGSTOP: a stalled disk): the caller goes on at once, holds
    what the pipe does not take up to its backlog, counts what lies beyond as dropped;
    once the process runs again, the close delivers everything that was held."""
    rec = Recorder(tmp_path / "bag", TOPICS, max_messages=100)
    rec.backlog_bytes = 2 << 20
    assert not os.get_blocking(rec._fd)  # a blocking write would hang below, not return
    os.kill(rec._proc.pid, signal.SIGSTOP)
    try:
        payload = [bytes(1000)] * 100
        for k in range(100):  # 10 MB: the pipe takes 1 MiB, the backlog 2 MiB
            rec.add(["/a"] * 100, T0 + (k * 100 + np.arange(100)) * 1000, payload)
            rec.settle()
        assert rec.dropped > 0
    finally:
        os.kill(rec._proc.pid, signal.SIGCONT)
    rec.close()
    written = bag_summary(tmp_path / "bag")["messages"]
    assert written + rec.dropped == 10_000 and written >= 2_000


def test_the_process_dying_is_an_error_not_a_crash(tmp_path: Path) -> None:
    rec = Recorder(tmp_path / "bag", TOPICS)
    rec.add(["/a"], [T0], [b"x"])
    rec.flush()
    rec._proc.kill()
    rec._proc.wait()
    deadline = time.monotonic() + 30
    while rec.error is None and time.monotonic() < deadline:
        rec.add(["/a"] * 10, T0 + np.arange(10), [b"y"] * 10)
        rec.flush()
        time.sleep(0.02)
    assert rec.error is not None and "recording process stopped" in rec.error
    rec.add(["/a"] * 10, T0 + np.arange(10), [b"z"] * 10)
    rec.settle()
    rec.close()  # nothing raised: the caller goes on
    assert rec.dropped >= 10


CALLER = """
import os, signal, sys, time
import numpy as np
from pathlib import Path
from powertrain_sim.bag import Topic
from powertrain_sim.bag.reader import check_finalised, read_metadata
from powertrain_sim.bag.recorder import Recorder
rec = Recorder(Path(sys.argv[1]), [Topic("/a", "std_msgs/msg/Float64")], max_messages=50)
for k in range(40):
    rec.add(["/a"] * 25, 1_767_225_600_000_000_000 + (k * 25 + np.arange(25)) * 10**6,
            [bytes([k]) * 12] * 25)
    rec.settle()
rec.flush()
os.kill(os.getpid(), signal.SIGKILL)
"""


def test_a_killed_caller_leaves_a_finalised_bag_with_all_it_sent(tmp_path: Path) -> None:
    """SIGKILL of the recording's caller (the node): its process reads to the EOF and
    finalises the bag, which opens without recovery and holds every message sent."""
    bag = tmp_path / "bag"
    proc = subprocess.run([sys.executable, "-c", CALLER, str(bag)], capture_output=True,
                          timeout=120)
    assert proc.returncode == -signal.SIGKILL
    deadline = time.monotonic() + 60
    while True:  # the recording process finishes on its own, a moment after the kill
        try:
            check_finalised(bag)
            if read_metadata(bag)["message_count"] == 1000:  # the last thing it writes
                break
        except (BagError, OSError, KeyError):
            pass
        assert time.monotonic() < deadline, "the bag was not finalised"
        time.sleep(0.1)
    assert bag_summary(bag)["messages"] == 1000  # opens without recovery, all of it


def test_one_process_records_bag_after_bag_and_ends_when_discarded(tmp_path: Path) -> None:
    """``prestart`` starts the next recorder's process ahead (the node's configure): the
    next ``Recorder`` takes that very process, and after its close the one after it (the
    managed node's next activation) takes it again; a bag it refuses leaves it idle too;
    ``discard_spare`` ends it."""
    from powertrain_sim.bag import recorder

    recorder.discard_spare()
    recorder.prestart()
    proc = recorder._spare
    assert proc is not None
    for k in range(3):
        rec = Recorder(tmp_path / f"bag{k}", TOPICS)
        assert rec._proc is proc and recorder._spare is None
        rec.add(["/a"] * (k + 1), T0 + np.arange(k + 1), [bytes([k])] * (k + 1))
        rec.close()
        assert recorder._spare is proc and proc.poll() is None
        assert [m[3] for m in _messages(tmp_path / f"bag{k}")] == [bytes([k])] * (k + 1)
    with pytest.raises(BagError, match="exists"):
        Recorder(tmp_path / "bag0", TOPICS)
    assert recorder._spare is proc and proc.poll() is None
    recorder.discard_spare()
    assert proc.returncode == 0 and recorder._spare is None
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bag0", "bag1", "bag2"]


def test_a_split_recording_reports_its_files(tmp_path: Path) -> None:
    """Split by log time as ``max_file_duration_s`` asks (the node's ``max_bag_duration``):
    the files the process finished are reported (``recording_files`` in /diagnostics)."""
    rec = Recorder(tmp_path / "bag", TOPICS, chunk_period_s=0.05, max_file_duration_s=0.2)
    for k in range(10):  # 1 s of log time, 0.1 s a call
        rec.add(["/a"] * 100, T0 + (k * 100 + np.arange(100)) * 1_000_000, [b"abc"] * 100)
        rec.flush()
    rec.close()
    files = sorted(p.name for p in (tmp_path / "bag").glob("*.mcap"))
    assert len(files) == 5 and rec.file_count == 5
    assert len(_messages(tmp_path / "bag")) == 1000
