"""Bags as rosbag2 Jazzy writes them: schemas, CDR, metadata, read back by rosbags,
mcap_ros2 and the Go MCAP conformance checker."""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader

from powertrain_sim.bag import SENSOR_DATA, BagError, BagWriter, Topic, WriteBatch
from powertrain_sim.bag.cdr import JointStateLayout, encode_float64
from powertrain_sim.bag.schemas import schema_text, type_hash

from .conftest import ROOT

JS = "sensor_msgs/msg/JointState"


def test_schema_text_has_each_dependency_once() -> None:
    text = schema_text(JS)
    assert text.startswith("std_msgs/Header header\n")  # rosbags' normalised definition
    assert text.count("MSG: std_msgs/Header\n") == 1
    assert text.count("MSG: builtin_interfaces/Time\n") == 1
    assert ("\n" + "=" * 80 + "\nMSG: std_msgs/Header\n") in text
    assert "MSG:" not in schema_text("std_msgs/msg/Float64")
    assert type_hash(JS).startswith("RIHS01_") and len(type_hash(JS)) == 71


def test_the_known_types_are_what_rosbags_computes() -> None:
    """``known_types`` (looked up before rosbags' type store is built) holds exactly the
    definitions and hashes that store gives, for every type the project writes."""
    from powertrain_sim.bag import schemas
    from powertrain_sim.bag.known_types import KNOWN

    assert set(KNOWN) >= {JS, "std_msgs/msg/Float64", "diagnostic_msgs/msg/DiagnosticArray",
                          "diagnostic_msgs/msg/DiagnosticStatus"}
    store = schemas._store()
    for name, (text, digest) in KNOWN.items():
        assert (text, digest) == (store.generate_msgdef(name, ros_version=2)[0],
                                  str(store.hash_rihs01(name)))


def _installed(pkg: str, name: str, suffix: str) -> Path:
    import sys

    for prefix in [*os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep), sys.prefix]:
        path = Path(prefix) / "share" / pkg / "msg" / f"{name}{suffix}"
        if prefix and path.is_file():
            return path
    pytest.skip(f"{pkg}/msg/{name}{suffix} not installed")


def _normalised(text: str, pkg: str) -> list[str]:
    """A .msg text as rosbags writes it: no comments or blank lines, one space between
    words, message types with their package."""
    import re

    primitives = {"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16",
                  "uint16", "int32", "uint32", "int64", "uint64", "string", "wstring"}
    out = []
    for line in text.splitlines():
        words = line.split("#", 1)[0].split()
        if not words:
            continue
        base = re.sub(r"(\[.*\]|<=\d+)$", "", words[0])
        if base not in primitives and "/" not in base and "=" not in line:
            words[0] = f"{pkg}/{words[0]}"
        out.append(" ".join(words))
    return out


@pytest.mark.parametrize("msgtype", [JS, "std_msgs/msg/Float64",
                                     "diagnostic_msgs/msg/DiagnosticStatus",
                                     "rosgraph_msgs/msg/Clock"])
def test_rosbags_definitions_match_the_installed_messages(msgtype: str) -> None:
    """rosbags' generate_msgdef and hash_rihs01 (what the writer uses) against the files
    the ROS message packages install: the same hash, the same definition once comments
    and layout are normalised (rosbags drops them), section by section."""
    import json

    pkg, _, name = msgtype.split("/")
    installed = json.loads(_installed(pkg, name, ".json").read_text())
    want = next(e["hash_string"] for e in installed["type_hashes"] if e["type_name"] == msgtype)
    assert type_hash(msgtype) == want
    sections = schema_text(msgtype).split("\n" + "=" * 80 + "\n")
    assert _normalised(_installed(pkg, name, ".msg").read_text(), pkg) == sections[0].splitlines()
    for section in sections[1:]:
        head, _, body = section.partition("\n")
        dep_pkg, dep = head.removeprefix("MSG: ").split("/")
        assert _normalised(_installed(dep_pkg, dep, ".msg").read_text(), dep_pkg) == body.splitlines()


def test_cdr_matches_rclpy() -> None:
    from rclpy.serialization import deserialize_message, serialize_message
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64

    names = ("flywheel", "clutch_hub", "x")
    lay = JointStateLayout.build(names)
    rng = np.random.default_rng(0)
    st = np.array([1_767_225_600_123_456_789, 7])
    vals = [rng.normal(size=(2, 3)) for _ in range(3)]
    for i, raw in enumerate(lay.encode(st, *vals)):
        msg = deserialize_message(raw, JointState)
        assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == divmod(int(st[i]), 10**9)
        assert list(msg.name) == list(names) and msg.header.frame_id == ""
        for arr, got in zip(vals, (msg.position, msg.velocity, msg.effort), strict=True):
            np.testing.assert_array_equal(np.array(got), arr[i])
        assert len(raw) == len(serialize_message(msg))  # same layout, padding aside
    f = Float64()
    f.data = -2.5
    assert encode_float64(np.array([-2.5]))[0] == serialize_message(f)


def _write_demo(path: Path, n: int = 3000, **kw: object) -> None:
    lay = JointStateLayout.build(("flywheel",))
    ns = (np.arange(n) * 1_000_000 + 1_767_225_600_000_000_000).astype(np.int64)
    w0 = np.linspace(0, 100, n)
    topics = [Topic("/flywheel/joint_states", JS, SENSOR_DATA), Topic("/m", "std_msgs/msg/Float64")]
    with BagWriter(path, topics, custom_data={"k": "v"}, **kw) as w:
        w.write_many(["/flywheel/joint_states"], ns, lay.encode(ns, w0[:, None] * 0, w0[:, None]))
        w.write_many(["/m"], ns, encode_float64(w0))


@pytest.mark.parametrize("compression", ["", "zstd"])
def test_round_trip_rosbags_and_mcap_ros2(tmp_path: Path, compression: str) -> None:
    from mcap_ros2.reader import read_ros2_messages
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    bag = tmp_path / "demo"
    _write_demo(bag, compression=compression)
    assert sorted(os.listdir(bag)) == ["demo_0.mcap", "metadata.yaml"]
    with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as r:
        assert {c.topic: c.msgcount for c in r.connections} == {"/flywheel/joint_states": 3000,
                                                                "/m": 3000}
        vals = [r.deserialize(raw, c.msgtype).data for c, _, raw in r.messages()
                if c.topic == "/m"]
    np.testing.assert_allclose(vals, np.linspace(0, 100, 3000))
    decoded = [m for m in read_ros2_messages(str(bag / "demo_0.mcap"))
               if m.channel.topic == "/flywheel/joint_states"]
    assert len(decoded) == 3000 and decoded[-1].ros_msg.velocity[0] == pytest.approx(100.0)


def test_mcap_records_and_metadata(tmp_path: Path) -> None:
    bag = tmp_path / "demo"
    _write_demo(bag, compression="zstd")
    with (bag / "demo_0.mcap").open("rb") as fh:
        reader = make_reader(fh)
        header = reader.get_header()
        summary = reader.get_summary()
        assert header.profile == "ros2"
        assert {s.encoding for s in summary.schemas.values()} == {"ros2msg"}
        ch = {c.topic: c for c in summary.channels.values()}
        assert ch["/flywheel/joint_states"].message_encoding == "cdr"
        qos = yaml.safe_load(ch["/flywheel/joint_states"].metadata["offered_qos_profiles"])
        assert qos[0]["reliability"] == "best_effort" and qos[0]["depth"] == 5
        assert ch["/m"].metadata["topic_type_hash"] == type_hash("std_msgs/msg/Float64")
        assert summary.chunk_indexes and all(ci.compression == "zstd" for ci in summary.chunk_indexes)
        assert all(ci.message_index_offsets for ci in summary.chunk_indexes)
        records = list(reader.iter_metadata())
    assert [m.name for m in records] == ["rosbag2", "rosbag2"]  # at open and at close
    final = yaml.safe_load(records[-1].metadata["serialized_metadata"])
    info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert final == info
    assert info["version"] == 9 and info["storage_identifier"] == "mcap"
    assert info["ros_distro"] == "jazzy" and info["message_count"] == 6000
    assert info["duration"]["nanoseconds"] == 2999 * 1_000_000
    assert info["relative_file_paths"] == ["demo_0.mcap"] and info["compression_format"] == ""
    t = {e["topic_metadata"]["name"]: e for e in info["topics_with_message_count"]}
    meta = t["/flywheel/joint_states"]["topic_metadata"]
    assert isinstance(meta["offered_qos_profiles"], list) and meta["serialization_format"] == "cdr"
    assert meta["type_description_hash"] == type_hash(JS)
    assert info["custom_data"] == {"k": "v"}


def test_conformance_checker(tmp_path: Path) -> None:
    """The Go MCAP library's doctor accepts what we write (built here if go is available)."""
    tool = Path.home() / ".cache" / "mcapcheck"
    src = ROOT.parent / "shared" / "tools" / "mcapcheck"
    if not tool.exists():
        if shutil.which("go") is None or not src.is_dir():
            pytest.skip("no go toolchain or no shared/tools/mcapcheck")
        subprocess.run(["go", "build", "-o", str(tool), "."], cwd=src, check=True, timeout=600,
                       env={**os.environ, "GOFLAGS": "-mod=mod"}, capture_output=True)
    bag = tmp_path / "demo"
    _write_demo(bag, compression="zstd")
    proc = subprocess.run([str(tool), "doctor", str(bag / "demo_0.mcap")], capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 0 and "doctor: OK" in proc.stdout, proc.stdout + proc.stderr
    for demo in ("startup_demo", "shutdown_demo"):
        proc = subprocess.run([str(tool), "doctor", str(ROOT / "bags" / demo / f"{demo}_0.mcap")],
                              capture_output=True, text=True, timeout=120)
        assert "doctor: OK" in proc.stdout


def test_refuses_to_overwrite_and_unwritable_path(tmp_path: Path) -> None:
    bag = tmp_path / "demo"
    _write_demo(bag)
    with pytest.raises(BagError, match="refusing to overwrite"):
        _write_demo(bag)
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        # root ignores permissions: then use a path below a regular file
        target = bag / "demo_0.mcap" / "sub" if os.access(ro, os.W_OK) else ro / "x"
        with pytest.raises(BagError, match="cannot create"):
            BagWriter(target, [Topic("/m", "std_msgs/msg/Float64")])
    finally:
        ro.chmod(0o700)


def test_disk_full_is_reported_and_writing_goes_on(tmp_path: Path) -> None:
    """ENOSPC from the OS (the file is swapped for /dev/full): one error, counted drops."""
    w = BagWriter(tmp_path / "full", [Topic("/m", "std_msgs/msg/Float64")], chunk_period_s=0.001)
    full = os.open("/dev/full", os.O_WRONLY)
    os.dup2(full, w._fh.fileno())
    os.close(full)
    ns = np.arange(2000, dtype=np.int64) * 1_000_000
    for i in range(0, 2000, 100):
        w.write_many(["/m"], ns[i:i + 100], encode_float64(np.zeros(100)))
    w.close()
    assert w.error is not None and "writing stopped" in w.error
    assert w.dropped > 0


def test_vectorised_decoder_handles_mixed_layouts() -> None:
    """Messages of other layouts fall back to the general decoder; skips are classified."""
    from rosbags.typesys import Stores, get_typestore

    from powertrain_sim.bag.cdr import SMALL_BATCH, decode_joint_velocity

    ts = get_typestore(Stores.ROS2_JAZZY)
    js, hdr, tm = (ts.types[n] for n in ("sensor_msgs/msg/JointState", "std_msgs/msg/Header",
                                         "builtin_interfaces/msg/Time"))

    def msg(i: int, names: list[str], vel: list[float], frame: str = "") -> bytes:
        m = js(header=hdr(stamp=tm(sec=i, nanosec=500), frame_id=frame), name=names,
               position=np.zeros(len(names)), velocity=np.array(vel), effort=np.zeros(0))
        return bytes(ts.serialize_cdr(m, "sensor_msgs/msg/JointState"))

    raws = [msg(0, ["flywheel"], [1.0]), msg(1, ["flywheel"], [2.0]),
            msg(2, ["a", "flywheel"], [0.0, 3.0], frame="base"),  # another layout
            msg(3, ["crank"], [4.0]), msg(4, ["flywheel"], []), msg(5, ["flyWHEEL"], [6.0]),
            bytes(ts.serialize_cdr(js(header=hdr(stamp=tm(sec=6, nanosec=0), frame_id=""),
                                      name=["flywheel"], position=np.zeros(1),
                                      velocity=np.array([7.0]), effort=np.zeros(0)),
                                   "sensor_msgs/msg/JointState", little_endian=False))]
    k = SMALL_BATCH // len(raws) + 1  # more messages than SMALL_BATCH: decoded in groups
    t, w, status = decode_joint_velocity(raws * k, "flywheel")
    # 'crank' and 'flyWHEEL' share the length of the first layout but not its bytes, and
    # the big-endian one is not little-endian CDR: those three go to the general decoder
    assert status.tolist() == [0, 0, 0, 3, 2, 3, 3] * k
    np.testing.assert_allclose(w[:3], [1.0, 2.0, 3.0])
    assert t[:3].tolist() == [500, 1_000_000_500, 2_000_000_500]  # int64 ns, exact
    # one message at a time or a few (the live node's path) parses each layout itself:
    # same numbers
    for few in ([decode_joint_velocity([r], "flywheel") for r in raws],
                [[a[i : i + 1] for a in decode_joint_velocity(raws, "flywheel")]
                 for i in range(len(raws))]):
        assert [int(a[2][0]) for a in few] == [0, 0, 0, 1, 2, 1, 3]
        assert [(a[0][0], a[1][0]) for a in few[:3]] == list(zip(t[:3], w[:3], strict=True))

    class Reader:  # the general decoder, as the bag reader provides it
        def deserialize(self, raw: bytes, msgtype: str) -> object:
            return ts.deserialize_cdr(raw, msgtype)

    from powertrain_sim.bag.reader import _decode

    t, w, ok, skipped = _decode(Reader(), "sensor_msgs/msg/JointState", raws,
                                np.arange(7, dtype=np.int64), "flywheel")
    assert skipped == {"wrong_joint": 2, "empty_velocity": 1, "undecodable": 0}
    np.testing.assert_allclose(w[[0, 1, 2, 6]], [1.0, 2.0, 3.0, 7.0])
    assert ok.tolist() == [True, True, True, False, False, False, True]
    assert t[6] == 6_000_000_000  # through rosbags, also exact


def test_decoder_ignores_alignment_padding() -> None:
    """Fast CDR may leave alignment padding uninitialised: messages that differ only there
    have one layout, in the vectorised and in the one-message decoder."""
    from rosbags.typesys import Stores, get_typestore

    from powertrain_sim.bag.cdr import SMALL_BATCH, _parse_joint_state, decode_joint_velocity

    ts = get_typestore(Stores.ROS2_JAZZY)
    js, hdr, tm = (ts.types[n] for n in ("sensor_msgs/msg/JointState", "std_msgs/msg/Header",
                                         "builtin_interfaces/msg/Time"))
    raws = []
    for i, fill in enumerate((0x00, 0xAB, 0x5C)):
        m = js(header=hdr(stamp=tm(sec=i, nanosec=0), frame_id="ab"), name=["flywheel", "x"],
               position=np.zeros(0), velocity=np.array([10.0 + i, 0.0]), effort=np.zeros(0))
        raw = bytearray(ts.serialize_cdr(m, "sensor_msgs/msg/JointState"))
        lay = _parse_joint_state(bytes(raw))
        pads = [r for r in lay.variable if r not in ((4, 12), (lay.vel[0], lay.vel[0] + 16))]
        assert pads  # "ab\0" and "flywheel\0" end off the 4-byte grid
        for a, b in pads:
            raw[a:b] = bytes([fill]) * (b - a)
        raws.append(bytes(raw))
    k = SMALL_BATCH // len(raws) + 1  # decoded in groups
    t, w, status = decode_joint_velocity(raws * k, "flywheel")
    assert status.tolist() == [0] * 3 * k and w[:3].tolist() == [10.0, 11.0, 12.0]
    assert t[:3].tolist() == [0, 1_000_000_000, 2_000_000_000]
    alone = [decode_joint_velocity([r], "flywheel") for r in raws]
    assert [(a[0][0], a[1][0], a[2][0]) for a in alone] == [(0, 10.0, 0), (10**9, 11.0, 0),
                                                            (2 * 10**9, 12.0, 0)]


def test_write_batch_writes_what_single_calls_write(tmp_path: Path) -> None:
    """Gathered calls give the bag that one call per sample gives: same messages, order,
    times, counts; the tail that did not fill a batch is written by ``flush``."""
    topics = [Topic("/a", "std_msgs/msg/Float64"), Topic("/b", "std_msgs/msg/Float64")]
    rng = np.random.default_rng(1)
    samples = [(["/a", "/b"], np.array([i, i + 1]) * 1_000_000, list(encode_float64(rng.random(2))))
               for i in range(0, 1001, 2)]  # 1002 messages: the last 490 left for flush
    for name, batched in (("single", False), ("batched", True)):
        with BagWriter(tmp_path / name, topics) as w:
            batch = WriteBatch(w, max_messages=512)
            for names, ns, data in samples:
                batch.add(names, ns, data) if batched else w.write_many(names, ns, data)
            batch.flush()

    def read(name: str) -> list[tuple[str, int, bytes]]:
        with next((tmp_path / name).glob("*.mcap")).open("rb") as fh:
            return [(c.topic, m.log_time, m.data) for _, c, m in make_reader(fh).iter_messages()]

    got, want = read("batched"), read("single")
    assert len(want) == 1002 and got == want
    meta = [yaml.safe_load((tmp_path / n / "metadata.yaml").read_text()) for n in ("batched", "single")]
    assert meta[0]["rosbag2_bagfile_information"]["message_count"] == 1002
    assert (meta[0]["rosbag2_bagfile_information"]["topics_with_message_count"]
            == meta[1]["rosbag2_bagfile_information"]["topics_with_message_count"])


def test_interleaved_streams_are_parsed_once_each(monkeypatch) -> None:
    """The observer's node decodes flywheel and hub messages in turn, one at a time: each
    layout is parsed once, then recognised (the values are those of a fresh parse)."""
    from powertrain_sim.bag import cdr
    from powertrain_sim.bag.cdr import JointStateLayout, decode_joint_velocity

    parsed: list[bytes] = []
    parse = cdr._parse_joint_state

    def counting(raw: bytes):  # type: ignore[no-untyped-def]
        parsed.append(raw)
        return parse(raw)

    monkeypatch.setattr(cdr, "_parse_joint_state", counting)
    monkeypatch.setattr(cdr, "_LAYOUTS", [])
    ns = np.arange(50, dtype=np.int64) * 1_000_000
    streams = {}
    for joint in ("flywheel", "clutch_hub_joint"):
        lay = JointStateLayout.build((joint,))
        v = np.arange(50.0)[:, None] + len(joint)
        streams[joint] = lay.encode(ns, np.zeros((50, 1)), v, np.zeros((50, 1)))
    for i in range(50):
        for joint, raws in streams.items():
            t, w, status = decode_joint_velocity([raws[i]], joint)
            assert (int(t[0]), float(w[0]), int(status[0])) == (int(ns[i]), i + len(joint), 0)
    assert len(parsed) == 2
