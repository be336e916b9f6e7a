"""Reading foreign bags, rejecting bad ones, bag-in/bag-out estimation, crash recovery."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from powertrain_sim.bag import BagError, bag_summary, read_flywheel, recover
from powertrain_sim.estimator import Estimator
from powertrain_sim.models import frame as F
from powertrain_sim.offline import estimate_bag, synth_bag
from powertrain_sim.signals import startup_trace

from .conftest import ROOT

DEMO = ROOT / "bags" / "startup_demo"


def cli(*args: str, timeout: float = 600) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "powertrain_sim", *args], capture_output=True,
                          text=True, timeout=timeout)


def _foreign_bag(path: Path, storage: str, version: int = 9, joint: str = "flywheel") -> None:
    """A bag written by an independent implementation (rosbags), as rosbag2 would."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_JAZZY)
    js, hdr, tm = (ts.types[n] for n in ("sensor_msgs/msg/JointState", "std_msgs/msg/Header",
                                         "builtin_interfaces/msg/Time"))
    plugin = StoragePlugin.SQLITE3 if storage == "sqlite3" else StoragePlugin.MCAP
    with Writer(path, version=max(version, 8), storage_plugin=plugin) as w:
        conn = w.add_connection("/flywheel/joint_states", "sensor_msgs/msg/JointState", typestore=ts)
        for i in range(500):
            t_ns = 1_000_000_000 + i * 2_000_000
            msg = js(header=hdr(stamp=tm(sec=t_ns // 10**9, nanosec=t_ns % 10**9), frame_id="base"),
                     name=["other", joint], position=np.zeros(2), velocity=np.array([0.0, 50.0 + i]),
                     effort=np.zeros(0))
            w.write(conn, t_ns + 300_000, ts.serialize_cdr(msg, conn.msgtype))
    if version < 8:  # rewrite metadata as Humble (5) / Iron (7) did: QoS as one string
        meta = path / "metadata.yaml"
        doc = yaml.safe_load(meta.read_text())
        info = doc["rosbag2_bagfile_information"]
        info["version"] = version
        info.pop("ros_distro", None)
        for entry in info["topics_with_message_count"]:
            tm_ = entry["topic_metadata"]
            tm_["offered_qos_profiles"] = yaml.safe_dump(tm_["offered_qos_profiles"] or [])
            tm_.pop("type_description_hash", None)
        meta.write_text(yaml.safe_dump(doc))


@pytest.mark.parametrize(("storage", "version"), [("sqlite3", 9), ("mcap", 9), ("sqlite3", 8),
                                                  ("sqlite3", 5), ("mcap", 7)])
def test_reads_foreign_bags(tmp_path: Path, storage: str, version: int) -> None:
    bag = tmp_path / "foreign"
    _foreign_bag(bag, storage, version)
    src = read_flywheel(bag)
    assert src.stamps_ns.size == 500
    np.testing.assert_allclose(src.omega0, 50.0 + np.arange(500))
    np.testing.assert_array_equal(src.stamps_ns, 10**9 + np.arange(500) * 2_000_000)
    assert bag_summary(bag)["messages"] == 500


def test_estimate_on_foreign_sqlite_bag(tmp_path: Path, params) -> None:
    bag = tmp_path / "foreign"
    _foreign_bag(bag, "sqlite3", 5)
    res = estimate_bag(bag, tmp_path / "out", params)
    assert res.error is None and res.summary["samples"] == 500


@pytest.mark.parametrize(
    ("make", "words"),
    [
        (lambda p: p.mkdir(), "not a rosbag2 bag"),
        (lambda p: p.write_bytes(b"hello"), "not a rosbag2 bag"),
        (lambda p: (p.mkdir(), (p / "metadata.yaml").write_text("rosbag2_bagfile_information: 3")),
         "cannot open"),
    ],
)
def test_not_a_bag(tmp_path: Path, make, words: str) -> None:
    bag = tmp_path / "bad"
    make(bag)
    with pytest.raises(BagError, match=words):
        read_flywheel(bag)


def test_corrupt_and_wrong_inputs_give_one_line(tmp_path: Path) -> None:
    # wrong type on the requested topic
    out = tmp_path / "est"
    assert cli("estimate", str(DEMO), "--out", str(out)).returncode == 0
    proc = cli("estimate", str(out), "--out", str(tmp_path / "x"), "--input-topic",
               "/driveline/metrics/rattle_23")
    assert proc.returncode == 0  # Float64 is an accepted input type (rad/s by log time)
    for args, words in [
        (("--input-topic", "/driveline/clutch", "--joint", "flywheel"), "no usable sample"),
        (("--input-topic", "/nope"), "no topic /nope"),
    ]:
        proc = cli("estimate", str(out), "--out", str(tmp_path / "y"), *args)
        assert proc.returncode == 2 and words in proc.stderr and "Traceback" not in proc.stderr
    # garbage bytes where the MCAP file should be
    junk = tmp_path / "junk"
    junk.mkdir()
    (junk / "metadata.yaml").write_text((DEMO / "metadata.yaml").read_text())
    (junk / "startup_demo_0.mcap").write_bytes(os.urandom(5000))
    for command in (("bag", "info", str(junk)), ("estimate", str(junk), "--out", str(tmp_path / "z"))):
        proc = cli(*command)
        lines = proc.stderr.strip().splitlines()
        assert proc.returncode == 2 and len(lines) == 1 and "Traceback" not in proc.stderr


def test_empty_topic(tmp_path: Path) -> None:
    from powertrain_sim.bag import BagWriter, Topic

    with BagWriter(tmp_path / "empty", [Topic("/flywheel/joint_states", "sensor_msgs/msg/JointState")]):
        pass
    with pytest.raises(BagError, match="no messages"):
        read_flywheel(tmp_path / "empty")


def test_estimate_outputs_stamps_and_determinism(tmp_path: Path, params) -> None:
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    a, b = tmp_path / "a", tmp_path / "b"
    ra = estimate_bag(DEMO, a, params)
    estimate_bag(DEMO, b, params)
    src = read_flywheel(DEMO)
    with AnyReader([a], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as r:
        counts = {c.topic: c.msgcount for c in r.connections}
        assert set(counts) == {"/flywheel/joint_states", "/driveline/joint_states", "/driveline/clutch",
                               "/driveline/gear_mesh", "/driveline/metrics/theta01_dot_pp",
                               "/driveline/metrics/rattle_23", "/driveline/metrics/rattle_34",
                               "/driveline/orders"}
        orders = counts.pop("/driveline/orders")
        assert set(counts.values()) == {src.stamps_ns.size}
        assert abs(orders - 15.625 * src.stamps_ns.size / 1000) < 5  # the order tracks, 15.6 Hz
        clutch = [r.deserialize(raw, c.msgtype) for c, _, raw in r.messages()
                  if c.topic == "/driveline/clutch"]
        pp = [r.deserialize(raw, c.msgtype).data for c, _, raw in r.messages()
              if c.topic == "/driveline/metrics/theta01_dot_pp"]
        js = next(r.deserialize(raw, c.msgtype) for c, _, raw in r.messages()
                  if c.topic == "/driveline/joint_states")
    assert list(js.name) == ["flywheel", "clutch_hub", "input_shaft", "countershaft", "output_gear"]
    stamps = np.array([m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in clutch])
    np.testing.assert_array_equal(stamps, src.stamps_ns)  # output stamped with the sample's stamp
    # the pp topic at the end is the estimator's sliding window; the summary's since-start
    est = Estimator(params, average=True)
    est.push_ns(src.stamps_ns, src.omega0)
    assert pp[-1] == est.windowed_metrics().theta01_dot_pp
    assert ra.summary["metrics_since_start"]["theta01_dot_pp_rpm"] == pytest.approx(
        est.since_start_metrics().to_json()["theta01_dot_pp_rpm"], rel=1e-12)
    assert ra.summary["metrics_last_window"]["theta01_dot_pp_rpm"] == pytest.approx(
        est.windowed_metrics().to_json()["theta01_dot_pp_rpm"], rel=1e-12)
    # two runs, same message data
    from mcap.reader import make_reader

    def data(bag: Path) -> list[tuple[int, int, bytes]]:
        with next(bag.glob("*.mcap")).open("rb") as fh:
            return [(ch.topic, m.log_time, m.data) for _, ch, m in make_reader(fh).iter_messages()]

    assert data(a) == data(b)
    info = yaml.safe_load((a / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    cd = info["custom_data"]
    assert json.loads(cd["powertrain_sim.params"]) == params.to_dict()
    assert json.loads(cd["powertrain_sim.input_counts"])["accepted"] == src.stamps_ns.size
    assert "powertrain_sim.version" in cd


def test_output_rate(tmp_path: Path, params) -> None:
    res = estimate_bag(DEMO, tmp_path / "fast", params, output_rate_hz=4000.0)
    s = bag_summary(tmp_path / "fast")
    counts = {t["topic"]: t["count"] for t in s["topics"]}
    assert counts["/driveline/gear_mesh"] == 1 + 4 * (res.summary["samples"] - 1)
    with pytest.raises(BagError, match="whole multiple"):
        estimate_bag(DEMO, tmp_path / "odd", params, output_rate_hz=1500.0)


def _band_power(x: np.ndarray, fs: float, lo: float, hi: float) -> float:
    x = x - x.mean()
    spec = np.fft.rfft(x * np.hanning(x.size))
    f = np.fft.rfftfreq(x.size, 1 / fs)
    return float(np.sum(np.abs(spec[(f > lo) & (f < hi)]) ** 2) / x.size**2)


def test_mean_filter_suppresses_mesh_mode_aliasing(params) -> None:
    """At 1 kHz the 2.5 kHz mesh mode folds to ~485 Hz. Against the truth (25 kHz frames),
    instantaneous samples inflate the 450-500 Hz band several times; the published mean
    frames stay close to the true band power."""
    tr = startup_trace(duration_s=1.5)
    block = Estimator(params, average=True).push(tr.t, tr.omega0)
    truth = Estimator(params, n_out=25).push(tr.t, tr.omega0).frames
    p_true = _band_power(truth[:, F.OMEGA4], 25000.0, 450.0, 500.0)
    p_inst = _band_power(block.frames[:, F.OMEGA4], 1000.0, 450.0, 500.0)
    p_mean = _band_power(block.published[:, F.OMEGA4], 1000.0, 450.0, 500.0)
    assert p_inst / p_true > 2.0
    assert abs(np.log(p_mean / p_true)) < 0.5 * abs(np.log(p_inst / p_true))


def test_synth_regenerates_bundled_bags(tmp_path: Path) -> None:
    """synth makes the bundled start-up bag again: the same messages, stamps and layout bit
    for bit, the speeds to rounding. Not the speeds' bits: numpy's sin and cos differ by an
    ulp between CPUs (SIMD paths; seen between the machine that made the bag and an AMD EPYC)."""
    n = synth_bag(startup_trace(), tmp_path / "again")
    assert n == 4001
    for bag in (DEMO, ROOT / "bags" / "shutdown_demo"):
        assert sum(f.stat().st_size for f in bag.iterdir()) < 5 * 2**20
    again, shipped = read_flywheel(tmp_path / "again"), read_flywheel(DEMO)
    assert (again.topic, again.msgtype) == (shipped.topic, shipped.msgtype)
    assert np.array_equal(again.stamps_ns, shipped.stamps_ns)
    assert np.array_equal(again.log_ns, shipped.log_ns)
    assert [len(m) for m in again.raw] == [len(m) for m in shipped.raw]
    np.testing.assert_allclose(again.omega0, shipped.omega0, rtol=1e-13, atol=0.0)


WRITER_SCRIPT = """
import sys, time, numpy as np
from powertrain_sim.bag import BagWriter, Topic
from powertrain_sim.bag.cdr import encode_float64
w = BagWriter(sys.argv[1], [Topic('/m', 'std_msgs/msg/Float64')], chunk_period_s=0.2,
              metadata_period_s=0.2)
i = 0
while True:  # 1 kHz of log time, as fast as it goes, until killed
    ns = (np.arange(i, i + 100) * 1_000_000).astype(np.int64)
    w.write_many(['/m'], ns, encode_float64(ns * 1e-9))
    i += 100
    if i == 3000: print('ready', flush=True)
    time.sleep(0.01)
"""


def test_sigkill_then_recover(tmp_path: Path) -> None:
    bag = tmp_path / "killed"
    proc = subprocess.Popen([sys.executable, "-c", WRITER_SCRIPT, str(bag)], stdout=subprocess.PIPE,
                            text=True)
    assert proc.stdout.readline().strip() == "ready"
    time.sleep(1.0)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=30)
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["message_count"] > 0  # rewritten periodically, not only at exit
    with pytest.raises(BagError):
        read_flywheel(bag, "/m")  # not readable as it is: no summary, no indexes
    rep = recover(bag)
    assert not rep.complete and rep.messages >= 3000
    written = meta["message_count"]
    assert rep.messages >= written - 200  # at most ~one 0.2 s chunk lost at 1 kHz
    src = read_flywheel(bag, "/m")
    assert src.stamps_ns.size == rep.messages
    np.testing.assert_allclose(src.omega0, src.stamps_ns * 1e-9)  # content intact, in order
    assert (bag / "killed_0.mcap.orig").exists() and (bag / "metadata.yaml.orig").exists()
    proc = cli("bag", "info", str(bag))
    assert proc.returncode == 0 and f"Messages:          {rep.messages}" in proc.stdout


def test_sigterm_finalises_the_bag(tmp_path: Path) -> None:
    big = tmp_path / "big"
    synth_bag(startup_trace(duration_s=120), big)
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "powertrain_sim", "estimate", str(big), "--out",
                             str(out)], stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 120
    while not (out / "out_0.mcap").exists() or (out / "out_0.mcap").stat().st_size < 2e6:
        assert time.time() < deadline and proc.poll() is None
        time.sleep(0.05)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 143 and "interrupted" in err  # 128 + SIGTERM
    s = bag_summary(out)  # complete: summary and indexes readable without recovery
    meta = yaml.safe_load((out / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert 0 < s["messages"] == meta["message_count"]


def test_estimate_recovers_from_time_that_jumps(tmp_path, params) -> None:
    """A recording that loops (its stamps start over) with one far-future outlier: every
    sample but the outlier is estimated, one time reset, and each output's stamp is its
    input sample's stamp to the nanosecond."""
    from powertrain_sim.bag import BagWriter, Topic
    from powertrain_sim.bag.cdr import JointStateLayout
    from powertrain_sim.offline import estimate_bag
    from powertrain_sim.outputs import read_driveline

    lay = JointStateLayout.build(("flywheel",))
    one = 1_767_225_600_123_456_789 + np.arange(400, dtype=np.int64) * 1_000_000
    ns = np.concatenate([one, one])
    ns[150] = one[0] + 10**15  # far in the future
    w = np.full((ns.size, 1), 80.0) + np.sin(np.arange(ns.size) / 30)[:, None]
    src = tmp_path / "looped"
    log = one[0] + np.arange(ns.size, dtype=np.int64) * 1_000_000  # arrival order
    with BagWriter(src, [Topic("/flywheel/joint_states", "sensor_msgs/msg/JointState")]) as wr:
        wr.write_many(["/flywheel/joint_states"], log, lay.encode(ns, np.zeros_like(w), w, np.zeros_like(w)))
    res = estimate_bag(src, tmp_path / "out", params, average=False)
    c = res.summary["input_counts"]
    assert (c["future"], c["time_resets"], c["backwards"], c["accepted"]) == (1, 1, 0, ns.size - 1)
    rec = read_driveline(tmp_path / "out")
    got = np.sort(rec.frames[:, 0] * 1e9).round().astype(np.int64) + rec.t0_ns
    want = np.sort(np.delete(ns, 150))
    np.testing.assert_array_equal(got, want)
