"""Long recordings: split files (each finalised, all listed), zstd chunks, a disk that
fills up for real (a small tmpfs), recovery of split bags, readers over split bags."""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader

from powertrain_sim.bag import BagWriter, Topic, bag_summary, read_flywheel, recover
from powertrain_sim.bag.cdr import JointStateLayout, encode_float64

from .conftest import ROOT

JS = "sensor_msgs/msg/JointState"
T0 = 1_767_225_600_000_000_000
TOPICS = [Topic("/flywheel/joint_states", JS), Topic("/m", "std_msgs/msg/Float64")]
DEMO = ROOT / "bags" / "startup_demo"
#: the MCAP conformance checker built on the official Go library, where one is at hand
MCAPCHECK = os.environ.get("MCAPCHECK") or shutil.which("mcapcheck")


def _messages(n: int, start: int = 0) -> tuple[np.ndarray, list[bytes], list[bytes]]:
    ns = (T0 + (start + np.arange(n)) * 1_000_000).astype(np.int64)
    w = 50.0 + (start + np.arange(n)) * 1e-3
    lay = JointStateLayout.build(("flywheel",))
    return ns, lay.encode(ns, w[:, None] * 0, w[:, None]), encode_float64(w)


def _feed(w: BagWriter, n: int, start: int = 0, block: int = 100) -> None:
    """1 kHz of log time on both topics, ``block`` samples a call (as the node gathers)."""
    for a in range(start, start + n, block):
        ns, js, m = _messages(min(block, start + n - a), a)
        w.write_many(["/flywheel/joint_states"] * len(ns) + ["/m"] * len(ns),
                     np.concatenate([ns, ns]), js + m)


def _meta(bag: Path) -> dict:
    return yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]


def _check_file(path: Path) -> dict[int, int]:
    """A complete, conforming MCAP: summary and footer read, every message through the
    index, CRCs checked (and the Go library's doctor where it is installed); its counts."""
    with path.open("rb") as fh:
        reader = make_reader(fh, validate_crcs=True)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None, path
        n = sum(1 for _ in reader.iter_messages())
    assert n == summary.statistics.message_count
    if MCAPCHECK:
        proc = subprocess.run([MCAPCHECK, "doctor", str(path)], capture_output=True, text=True)
        assert proc.returncode == 0 and "doctor: OK" in proc.stdout, proc.stdout + proc.stderr
    return dict(summary.statistics.channel_message_counts)


def test_split_by_duration_finalises_every_file_and_lists_them(tmp_path: Path) -> None:
    bag = tmp_path / "long"
    with BagWriter(bag, TOPICS, chunk_period_s=0.1, max_file_duration_s=1.0) as w:
        _feed(w, 3500)
    meta = _meta(bag)
    names = [f"long_{i}.mcap" for i in range(4)]
    assert meta["relative_file_paths"] == names
    assert sorted(p.name for p in bag.glob("*.mcap")) == names
    for i, entry in enumerate(meta["files"]):
        assert entry["path"] == names[i]
        counts = _check_file(bag / names[i])
        assert entry["message_count"] == sum(counts.values()) == (2000 if i < 3 else 1000)
        # each file begins at its first message and spans less than max_file_duration_s
        assert entry["starting_time"]["nanoseconds_since_epoch"] == T0 + i * 1_000_000_000
        assert entry["duration"]["nanoseconds"] == (999 if i < 3 else 499) * 1_000_000
    assert meta["message_count"] == 7000
    s = bag_summary(bag)  # rosbags' AnyReader over all the files
    assert s["messages"] == 7000 and s["files"] == names
    src = read_flywheel(bag)
    assert src.stamps_ns.size == 3500 and np.all(np.diff(src.stamps_ns) == 1_000_000)


def test_split_by_size(tmp_path: Path) -> None:
    bag = tmp_path / "sized"
    with BagWriter(bag, TOPICS, chunk_period_s=0.1, max_file_bytes=100_000) as w:
        _feed(w, 3000)
    files = [bag / f for f in _meta(bag)["relative_file_paths"]]
    assert len(files) >= 5
    chunk = max(f.stat().st_size for f in files) - 100_000  # at most one chunk and the summary
    for f in files[:-1]:
        assert f.stat().st_size >= 100_000 and chunk < 30_000
    assert sum(sum(_check_file(f).values()) for f in files) == 6000
    assert bag_summary(bag)["messages"] == 6000


def test_zstd_chunks_and_a_forced_recover_keeps_them(tmp_path: Path) -> None:
    plain, packed = tmp_path / "plain", tmp_path / "packed"
    for path, comp in ((plain, ""), (packed, "zstd")):
        with BagWriter(path, TOPICS, compression=comp, max_file_duration_s=1.0) as w:
            _feed(w, 2500)
    size = {p: sum(f.stat().st_size for f in p.glob("*.mcap")) for p in (plain, packed)}
    assert size[packed] < 0.6 * size[plain]
    assert _meta(packed)["compression_format"] == ""  # rosbag2's own: not for MCAP chunks
    assert bag_summary(packed)["messages"] == 5000
    originals = {f.name: f.read_bytes() for f in packed.glob("*.mcap")}
    rep = recover(packed)  # complete: nothing rewritten
    assert rep.complete and not rep.rewritten and not rep.metadata_rewritten
    assert {f.name: f.read_bytes() for f in packed.glob("*.mcap")} == originals
    rep = recover(packed, force=True)
    assert rep.rewritten == tuple(sorted(originals)) and rep.messages == 5000
    for name, data in originals.items():
        assert (packed / f"{name}.orig").read_bytes() == data
        with (packed / name).open("rb") as fh:
            summary = make_reader(fh).get_summary()
        assert {c.compression for c in summary.chunk_indexes} == {"zstd"}
        _check_file(packed / name)


KILLED = """
import os, sys, numpy as np
sys.path.insert(0, sys.argv[3])
from tests.test_bag_split import TOPICS, _feed
from powertrain_sim.bag import BagWriter
w = BagWriter(sys.argv[1], TOPICS, chunk_period_s=0.1, max_file_duration_s=1.0,
              metadata_period_s=0.0, clock=lambda: 0.0)  # chunks closed by log time only
_feed(w, int(sys.argv[2]))
os._exit(0)  # like SIGKILL: no close, nothing flushed by Python
"""


@pytest.mark.parametrize("samples", [2550, 3001], ids=["mid_file", "before_first_of_a_file"])
def test_recover_a_split_bag_rewrites_only_the_open_file(tmp_path: Path, samples: int) -> None:
    """Killed in the middle of its third file, or right after it began a fourth whose first
    message never reached the disk: the complete files stay as they are, the last one is
    rewritten (an empty but valid file in the second case), metadata.yaml lists them all."""
    bag = tmp_path / "killed"
    subprocess.run([sys.executable, "-c", KILLED, str(bag), str(samples), str(ROOT)], check=True,
                   timeout=120, cwd=ROOT)
    files = sorted(bag.glob("*.mcap"))
    before = {f.name: f.read_bytes() for f in files[:-1]}
    for f in files[:-1]:
        _check_file(f)
    rep = recover(bag)
    last = files[-1].name
    assert not rep.complete and rep.rewritten == (last,) and rep.metadata_rewritten
    assert {f.name: f.read_bytes() for f in files[:-1]} == before
    counts = [sum(_check_file(f).values()) for f in files]
    meta = _meta(bag)
    assert meta["relative_file_paths"] == [f.name for f in files]
    assert [e["message_count"] for e in meta["files"]] == counts
    if samples == 3001:
        assert len(files) == 4 and counts == [2000, 2000, 2000, 0]
    else:
        assert len(files) == 3 and counts[:2] == [2000, 2000] and 900 <= counts[2] <= 1100
    assert bag_summary(bag)["messages"] == sum(counts) == rep.messages
    assert recover(bag).rewritten == ()  # complete now: left alone


def _split_copy(src: Path, dst: Path, seconds: float) -> None:
    """The bag's input topic, written again split every ``seconds``."""
    fw = read_flywheel(src)
    with BagWriter(dst, [Topic(fw.topic, fw.msgtype)], max_file_duration_s=seconds) as w:
        w.write_many([fw.topic], fw.log_ns, fw.raw)


def _split_copy_all(src: Path, dst: Path, seconds: float) -> None:
    """Every topic of a one-file bag, written again split every ``seconds``."""
    with next(src.glob("*.mcap")).open("rb") as fh:
        reader = make_reader(fh)
        summary = reader.get_summary()
        topics = [Topic(c.topic, summary.schemas[c.schema_id].name) for c in summary.channels.values()]
        msgs = [(ch.topic, m.log_time, m.data) for _, ch, m in reader.iter_messages()]
    custom = _meta(src)["custom_data"]
    with BagWriter(dst, topics, custom_data=custom, max_file_duration_s=seconds) as w:
        w.write_many([t for t, _, _ in msgs], np.array([t for _, t, _ in msgs], dtype=np.int64),
                     [d for _, _, d in msgs])


def test_estimate_and_analyze_read_a_split_bag(tmp_path: Path,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    """estimate over a split input bag gives what it gives over the one-file bag; analyze
    reads the driveline outputs from a split recording; bag info lists every file (the
    commands in-process: a subprocess would add only its imports)."""
    from powertrain_sim import cli

    def command(*argv: str) -> str:
        capsys.readouterr()
        assert cli.main(list(argv)) == 0, capsys.readouterr().err
        return capsys.readouterr().out

    split = tmp_path / "split"
    _split_copy(DEMO, split, 0.5)
    assert len(_meta(split)["files"]) >= 4
    outs = {name: yaml.safe_load(command("estimate", str(bag), "--out", str(tmp_path / f"est_{name}"),
                                         "--json"))
            for name, bag in (("whole", DEMO), ("split", split))}
    assert outs["split"]["metrics_since_start"] == outs["whole"]["metrics_since_start"]
    assert outs["split"]["metrics_last_window"] == outs["whole"]["metrics_last_window"]
    assert outs["split"]["samples"] == outs["whole"]["samples"]
    outputs = tmp_path / "outputs_split"
    _split_copy_all(tmp_path / "est_whole", outputs, 1.0)
    assert len(_meta(outputs)["files"]) >= 4
    for name, bag in (("whole", tmp_path / "est_whole"), ("split", outputs)):
        out = command("analyze", str(bag), "--out", str(tmp_path / f"report_{name}"), "--no-png")
        # the demo's one start-up, and the rattle episodes after it (counted by kind)
        events = next(ln.split(None, 1)[1] for ln in out.splitlines()
                      if ln.split()[:1] == ["events"])
        assert events.startswith("1 start-up, ") and "rattle episode" in events, out
    reports = [json.loads((tmp_path / f"report_{n}" / "metrics.json").read_text())
               for n in ("whole", "split")]
    for r in reports:
        r.pop("bag")
    assert reports[0] == reports[1]  # the same figures from the split recording
    assert (tmp_path / "report_split" / "report.html").is_file()
    assert not list((tmp_path / "report_split").glob("*.png"))  # --no-png
    assert "split_3.mcap" in command("bag", "info", str(split))


@contextlib.contextmanager
def small_disk(tmp_path: Path, size: str) -> Iterator[Path]:
    """A real filesystem of ``size`` (tmpfs), or a skip where mounting is not allowed."""
    mnt = tmp_path / "disk"
    mnt.mkdir()
    proc = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(mnt)],
                          capture_output=True, text=True)
    if proc.returncode != 0:
        pytest.skip(f"cannot mount a small tmpfs here ({proc.stderr.strip()})")
    try:
        yield mnt
    finally:
        subprocess.run(["umount", "-l", str(mnt)], check=False)


def test_a_full_disk_stops_the_writer_with_every_file_finalised(tmp_path: Path) -> None:
    with small_disk(tmp_path, "1m") as disk:
        bag = disk / "full"
        w = BagWriter(bag, TOPICS, chunk_period_s=0.1, max_file_bytes=300_000)
        _feed(w, 20_000)  # ~4 MB: far more than the disk holds
        assert w.error is not None and "No space left" in w.error and w.dropped > 0
        w.close()
        meta = _meta(bag)
        files = [bag / f for f in meta["relative_file_paths"]]
        assert len(files) >= 2
        counts = [sum(_check_file(f).values()) for f in files]  # every file finalised
        assert [e["message_count"] for e in meta["files"]] == counts
        s = bag_summary(bag)  # readable as it is, no recover needed
        assert s["messages"] == sum(counts) == meta["message_count"] > 0
        assert w.dropped == 40_000 - sum(counts)


@pytest.mark.parametrize(("case", "min_free"), [("full", 0), ("low", 1_500_000)])
def test_live_session_stops_recording_on_a_full_or_low_disk(tmp_path: Path, params, case: str,
                                                              min_free: int) -> None:
    """The session's recording on a disk that fills up (a write fails), and on one with less
    free space than its limit: the recording stops cleanly with a plain word in the report,
    the log and the alarm, and the estimator goes on publishing."""
    from powertrain_sim.live.monitor import Monitor
    from powertrain_sim.live.session import DISK_CHECK_S, InputSpec, LiveSession, RecordingSpec
    from powertrain_sim.outputs import OUTPUT_TOPICS

    names = {n: "/" + n for n, _ in OUTPUT_TOPICS}
    lay = JointStateLayout.build(("flywheel",))
    with small_disk(tmp_path, "2m") as disk:
        wall, now, logged = [100.0], [T0], []
        rec = RecordingSpec(disk, "/flywheel/joint_states", True, names, {},
                            min_free_bytes=min_free)
        s = LiveSession(Monitor(params), InputSpec(), lambda: now[0], lambda: wall[0],
                        lambda text, err: logged.append((text, err)), rec)
        published: list = []
        report: dict[str, str] = {}
        for k in range(60):  # 6 s of 1 kHz input, 100 samples a drain, a report a second
            ns = T0 + (k * 100 + np.arange(100, dtype=np.int64)) * 1_000_000
            for raw in lay.encode(ns, np.zeros((100, 1)), np.full((100, 1), 80.0),
                                  np.zeros((100, 1))):
                now[0] += 1_000_000
                s.receive(raw)
            s.drain(published.append)
            wall[0] += 0.1
            if k % 10 == 9:
                wall[0] += DISK_CHECK_S
                report = s.report()
        # the recording's own process meets the full disk: its word comes when it comes
        deadline = time.monotonic() + 60.0
        while s.recording_stopped is None and time.monotonic() < deadline:
            time.sleep(0.05)
            wall[0] += DISK_CHECK_S
            report = s.report()
        assert s.recording_stopped is not None
        assert report["recording_state"].startswith("stopped: "), report
        why = "write failed" if case == "full" else "disk low"
        assert why in report["recording_state"] and why in s.recording_stopped
        alarm = s.recording_alarm()
        assert alarm is not None and alarm[0] == 2 and why in alarm[1]
        assert sum("recording stopped" in t and err for t, err in logged) == 1
        assert sum(m.stamps_ns.size for m in published) == 6000  # estimation went on
        bag = s.close(published.append)
        assert bag is not None
        info = bag_summary(bag)  # finalised: readable without recover
        assert 0 < info["messages"] == _meta(bag)["message_count"]
        for f in bag.glob("*.mcap"):
            _check_file(f)
