"""A bag's life beyond the happy path: permissions, a recorder killed before finalising
(before its first message too), recovery with backups, an exception between writes."""

from __future__ import annotations

import os
import stat
import struct
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader

from powertrain_sim.bag import (
    BagError,
    BagWriter,
    Topic,
    UnfinalisedBagError,
    bag_summary,
    read_flywheel,
    recover,
)
from powertrain_sim.bag.cdr import JointStateLayout, encode_float64
from powertrain_sim.bag.mcapfile import McapFile
from powertrain_sim.outputs import has_driveline

JS = "sensor_msgs/msg/JointState"
T0 = 1_767_225_600_000_000_000
TOPICS = [Topic("/flywheel/joint_states", JS), Topic("/m", "std_msgs/msg/Float64")]


def _messages(n: int, start: int = 0) -> tuple[np.ndarray, list[bytes], list[bytes]]:
    ns = (T0 + (start + np.arange(n)) * 1_000_000).astype(np.int64)
    w = np.linspace(0.0, 100.0, n)
    lay = JointStateLayout.build(("flywheel",))
    return ns, lay.encode(ns, w[:, None] * 0, w[:, None]), encode_float64(ns * 1e-9)


def _write(path: Path, n: int = 2000) -> None:
    ns, js, m = _messages(n)
    with BagWriter(path, TOPICS, chunk_period_s=0.2) as w:
        w.write_many(["/flywheel/joint_states"], ns, js)
        w.write_many(["/m"], ns, m)


def _truncate_before_summary(mcap: Path) -> None:
    """Cut a finished MCAP at its summary (footer: opcode, length, summary_start, ...,
    then the magic): what a recorder killed after its last chunk leaves."""
    data = mcap.read_bytes()
    footer = len(data) - 8 - (1 + 8 + 8 + 8 + 4)
    (summary_start,) = struct.unpack_from("<Q", data, footer + 9)
    mcap.write_bytes(data[:summary_start])


def _cli(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "powertrain_sim", *args], capture_output=True,
                          text=True, timeout=300, cwd=cwd)


def test_metadata_yaml_is_as_readable_as_the_mcap(tmp_path: Path) -> None:
    old = os.umask(0o022)
    try:
        _write(tmp_path / "b")
    finally:
        os.umask(old)
    mode = {p.name: stat.S_IMODE(p.stat().st_mode) for p in (tmp_path / "b").iterdir()}
    assert mode == {"b_0.mcap": 0o644, "metadata.yaml": 0o644}


def test_unfinalised_bag_names_recover_in_one_line(tmp_path: Path) -> None:
    bag = tmp_path / "cut"
    _write(bag)
    _truncate_before_summary(bag / "cut_0.mcap")
    for read in (bag_summary, read_flywheel, has_driveline):
        with pytest.raises(UnfinalisedBagError) as err:
            read(bag)
        msg = str(err.value)
        assert "\n" not in msg and f"powertrain-sim bag recover {bag}" in msg
        assert "magic" not in msg.lower()
    assert isinstance(err.value, BagError)  # callers catching BagError still do
    proc = _cli("bag", "info", str(bag))
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "powertrain-sim bag recover" in lines[0], proc.stderr


def test_recover_keeps_backups_of_what_it_rewrites(tmp_path: Path) -> None:
    bag = tmp_path / "cut"
    _write(bag)
    _truncate_before_summary(bag / "cut_0.mcap")
    cut, meta = (bag / "cut_0.mcap").read_bytes(), (bag / "metadata.yaml").read_bytes()
    rep = recover(bag)
    assert not rep.complete and rep.topics == {"/flywheel/joint_states": 2000, "/m": 2000}
    assert (bag / "cut_0.mcap.orig").read_bytes() == cut
    assert (bag / "metadata.yaml.orig").read_bytes() == meta
    assert bag_summary(bag)["messages"] == 4000  # readable again, nothing lost
    before = {p.name: (p.read_bytes(), p.stat().st_mtime_ns) for p in bag.iterdir()}
    again = recover(bag)  # a complete bag: not touched at all
    assert again.complete and again.messages == 4000
    assert not again.rewritten and not again.metadata_rewritten
    assert {p.name: (p.read_bytes(), p.stat().st_mtime_ns) for p in bag.iterdir()} == before
    forced = recover(bag, force=True)  # asked to: rewritten, the older original still kept
    assert forced.complete and forced.rewritten == ("cut_0.mcap",) and forced.messages == 4000
    assert (bag / "cut_0.mcap.orig").read_bytes() == cut
    assert sorted(p.name for p in bag.iterdir()) == ["cut_0.mcap", "cut_0.mcap.orig",
                                                      "metadata.yaml", "metadata.yaml.orig"]


KILLED_AT_OPEN = """
import os, sys
from powertrain_sim.bag import BagWriter, Topic
w = BagWriter(sys.argv[1], [Topic("/flywheel/joint_states", "sensor_msgs/msg/JointState"),
                            Topic("/m", "std_msgs/msg/Float64")])
os._exit(0)  # like SIGKILL: no close, no buffers flushed by Python
"""


@pytest.mark.parametrize("lost", ["nothing", "the whole mcap"])
def test_recover_a_bag_killed_before_its_first_message(tmp_path: Path, lost: str) -> None:
    bag = tmp_path / "early"
    subprocess.run([sys.executable, "-c", KILLED_AT_OPEN, str(bag)], check=True, timeout=120)
    mcap = bag / "early_0.mcap"
    if lost != "nothing":
        mcap.write_bytes(b"")  # even the channel records gone: metadata.yaml declares them
    with pytest.raises(BagError):
        bag_summary(bag)
    rep = recover(bag)
    assert rep.messages == 0 and rep.topics == {"/flywheel/joint_states": 0, "/m": 0}
    s = bag_summary(bag)
    assert s["messages"] == 0
    assert {t["topic"]: (t["type"], t["count"]) for t in s["topics"]} == {
        "/flywheel/joint_states": (JS, 0), "/m": ("std_msgs/msg/Float64", 0)}
    proc = _cli("bag", "info", str(bag))
    assert proc.returncode == 0, proc.stderr


def test_close_in_finally_after_an_exception_between_writes(tmp_path: Path) -> None:
    bag = tmp_path / "exc"
    ns, js, m = _messages(1500)
    w = BagWriter(bag, TOPICS, chunk_period_s=0.2)
    with pytest.raises(RuntimeError):
        try:
            w.write_many(["/flywheel/joint_states"], ns[:1000], js[:1000])
            w.write_many(["/m"], ns[:1000], m[:1000])
            raise RuntimeError("the estimator failed between two blocks")
        finally:
            w.close()
    s = bag_summary(bag)  # finalised: summary and indexes, no recovery needed
    assert {t["topic"]: t["count"] for t in s["topics"]} == {"/flywheel/joint_states": 1000,
                                                             "/m": 1000}
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["message_count"] == 2000


def test_interrupt_between_a_chunk_write_and_its_bookkeeping_leaves_a_valid_file(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A KeyboardInterrupt (no flag handler installed) right after a chunk reached the file
    but before the writer booked it: close still writes a summary whose offsets are right
    (the chunk is simply not listed), so every reader opens the bag."""
    bag = tmp_path / "kb"
    ns, _, m = _messages(3000)
    real = McapFile._write_raw
    hits = []

    def write_then_interrupt(self: McapFile, data: bytes) -> None:
        real(self, data)
        if data[:1] == b"\x06" and not hits:  # the first chunk record (opcode 0x06)
            hits.append(len(data))
            raise KeyboardInterrupt

    monkeypatch.setattr(McapFile, "_write_raw", write_then_interrupt)
    w = BagWriter(bag, TOPICS[1:], chunk_period_s=0.2)
    with pytest.raises(KeyboardInterrupt):
        try:
            for i in range(0, 3000, 100):
                w.write_many(["/m"], ns[i:i + 100], m[i:i + 100])
        finally:
            w.close()
    assert hits
    with (bag / "kb_0.mcap").open("rb") as fh:
        reader = make_reader(fh)
        summary = reader.get_summary()
        listed = summary.statistics.message_count
        got = [msg.log_time for _, _, msg in reader.iter_messages()]
    assert len(got) == listed and 0 < listed < 3000  # the unbooked chunk is not listed
    assert got == sorted(got)
    assert bag_summary(bag)["messages"] == listed
