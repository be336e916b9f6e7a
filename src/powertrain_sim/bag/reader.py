"""Reading bags: rosbag2 directories in MCAP or sqlite3 storage, metadata v5 to v9
(Humble to Jazzy), through ``rosbags``; a bare ``.mcap`` file through ``mcap``. The input
of an MCAP bag (``read_flywheel``, ``read_hub``) is read from its files' summaries and
chunks without rosbags (``fast_connections``, ``mcapscan``), where nothing is unusual.

Every failure (not a bag, corrupt or truncated file, missing topic, wrong type, empty
topic) raises ``BagError`` with one line that says what and where; an MCAP without its
footer (a killed recorder's) raises ``UnfinalisedBagError``, which names ``bag recover``.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path, PurePath
from typing import Any

import numpy as np
import yaml

from .cdr import decode_joint_velocity
from .errors import BagError, UnfinalisedBagError
from .mcapscan import Messages, read_topics

JOINT_STATE = "sensor_msgs/msg/JointState"
FLOAT64 = "std_msgs/msg/Float64"
INPUT_TYPES = (JOINT_STATE, FLOAT64)


@dataclass
class FlywheelInput:
    """Flywheel samples of one topic: the usable samples' stamps (int64 ns) and speeds
    omega0 (rad/s), and every raw message with its log time (ns), for copying into an output
    bag."""

    topic: str
    msgtype: str
    stamps_ns: np.ndarray
    omega0: np.ndarray
    log_ns: np.ndarray
    raw: list[bytes]
    qos: list[dict[str, Any]] | None
    skipped: dict[str, int] = field(default_factory=dict)


@contextmanager
def open_bag(path: str | Path) -> Iterator[Any]:
    """A rosbags ``AnyReader`` over a rosbag2 directory, with errors turned into BagError."""
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    path = Path(path)
    check_bag_dir(path)
    try:
        reader = AnyReader([path], default_typestore=get_typestore(Stores.ROS2_JAZZY))
        reader.open()
    except Exception as exc:  # rosbags raises several types for broken bags
        raise BagError(f"{path}: cannot open the bag ({_why(exc)})") from None
    try:
        yield reader
    finally:
        reader.close()


def check_bag_dir(path: Path) -> None:
    """BagError unless ``path`` is a rosbag2 directory whose MCAP files are finalised."""
    if not path.exists():
        raise BagError(f"{path}: no such bag")
    if not path.is_dir() or not (path / "metadata.yaml").is_file():
        raise BagError(f"{path}: not a rosbag2 bag (a directory with metadata.yaml)")
    check_finalised(path)


def fast_connections(path: Path) -> tuple[dict[str, Any], list[tuple[str, str]]] | None:
    """(metadata, [(topic, type)] in rosbags' order) of an MCAP bag read from its files'
    summaries, without rosbags (its import and type store cost ~0.25 s, more than a short
    ``estimate``'s work); None where anything is unusual (not MCAP storage, a file
    without a summary, metadata that does not parse): rosbags then opens it and says
    what is wrong, as before."""
    from mcap.reader import make_reader

    try:
        meta = read_metadata(path)
        files = bag_files(meta)
        if meta.get("storage_identifier") != "mcap" or not files:
            return None
        seen: dict[str, str] = {}
        for name in files:
            with (path / name).open("rb") as fh:
                summary = make_reader(fh).get_summary()
            if summary is None:
                return None
            for c in sorted(summary.channels.values(), key=lambda c: c.id):
                schema = summary.schemas.get(c.schema_id)
                if schema is None or c.message_encoding != "cdr":
                    return None
                if seen.setdefault(c.topic, schema.name) != schema.name:
                    return None  # one topic of two types: rosbags' connections tell them apart
    except Exception:  # any surprise: rosbags' path and its one-line errors
        return None
    return meta, list(seen.items())


MCAP_MAGIC = b"\x89MCAP0\r\n"


def check_finalised(path: Path) -> None:
    """Raise ``UnfinalisedBagError`` if an MCAP file of the bag lacks its footer (the file
    does not end in the MCAP magic), as a killed recorder leaves it: the MCAP libraries
    would only say "File end magic is invalid"."""
    for mcap in sorted(path.glob("*.mcap")):
        try:
            with mcap.open("rb") as fh:
                size = fh.seek(0, 2)
                fh.seek(max(0, size - len(MCAP_MAGIC)))
                tail = fh.read()
                fh.seek(0)
                head = fh.read(len(MCAP_MAGIC))
        except OSError as exc:
            raise BagError(f"{path}: cannot read {mcap.name} ({exc.strerror})") from None
        if head == MCAP_MAGIC and (size < 2 * len(MCAP_MAGIC) or tail != MCAP_MAGIC):
            raise UnfinalisedBagError(path, mcap)


def _why(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return text[0] if text else exc.__class__.__name__


def scan_topics(path: Path, topics: list[str], meta: dict[str, Any] | None = None
                ) -> dict[str, Messages] | None:
    """The topics' messages (payloads, log times) of an open bag by ``mcapscan``'s fast
    path, in rosbags' order; ``None`` where it does not apply (rosbags' reader then).
    ``meta``: the bag's ``read_metadata``, if the caller has it."""
    meta = read_metadata(path) if meta is None else meta
    if meta.get("storage_identifier") != "mcap":
        return None
    return read_topics(path, bag_files(meta), topics)


def read_metadata(path: Path) -> dict[str, Any]:
    """metadata.yaml's ``rosbag2_bagfile_information`` (the bag is open: it parsed). libyaml's
    safe loader where PyYAML has it: ~10 ms a parse in pure Python, twice a short estimate."""
    loader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)
    text = (path / "metadata.yaml").read_text()
    return dict(yaml.load(text, Loader=loader)["rosbag2_bagfile_information"])


def bag_files(meta: dict[str, Any]) -> list[str]:
    """The bag's storage files, in order, as rosbags takes them: the names of
    ``relative_file_paths`` (v5-v9), else of ``files``."""
    listed = meta.get("relative_file_paths") or [
        f["path"] if isinstance(f, dict) else f for f in meta.get("files", [])]
    return [PurePath(str(x)).name for x in listed]


def bag_qos(path: Path, topic: str, meta: dict[str, Any] | None = None
            ) -> list[dict[str, Any]] | None:
    """Offered QoS profiles of a topic as metadata.yaml lists them (v9 list or older
    string); ``meta``: the bag's ``read_metadata``, if the caller has it."""
    try:
        info = read_metadata(path) if meta is None else meta
        for entry in info.get("topics_with_message_count", []):
            tm = entry["topic_metadata"]
            if tm["name"] == topic:
                qos = tm.get("offered_qos_profiles")
                return yaml.safe_load(qos) if isinstance(qos, str) else qos
    except (OSError, KeyError, TypeError, yaml.YAMLError):
        return None
    return None


def read_flywheel(path: str | Path, topic: str | None = None, joint: str = "flywheel") -> FlywheelInput:
    """Flywheel speed samples from a bag.

    ``sensor_msgs/JointState``: the velocity of joint ``joint``, stamped by header.stamp.
    ``std_msgs/Float64``: data in rad/s, stamped by the log time. Without ``topic``, the
    one topic of an input type (preferring ``/flywheel/joint_states``). Messages without
    the joint or with an empty velocity array are skipped and counted in ``skipped``.
    An MCAP bag is read without rosbags (``fast_connections``, ``scan_topics``).
    """
    path = Path(path)
    check_bag_dir(path)
    fast = fast_connections(path)
    if fast is not None:
        meta, conns = fast
        topic, msgtype = _input_topic(path, conns, topic)
        got = scan_topics(path, [topic], meta)
        if got is not None:
            return _flywheel(path, topic, msgtype, *got[topic], joint, meta, None)
    with open_bag(path) as reader:
        topic, msgtype = _input_topic(path, [(c.topic, c.msgtype) for c in reader.connections],
                                      topic)
        meta = read_metadata(path)
        fast_msgs = scan_topics(path, [topic], meta)
        if fast_msgs is not None:
            raw, log_ns = fast_msgs[topic]
        else:
            chosen = [c for c in reader.connections if c.topic == topic]
            raw, logs = [], []
            try:
                for _, t_ns, data in reader.messages(connections=chosen):
                    raw.append(bytes(data))
                    logs.append(t_ns)
            except Exception as exc:
                raise BagError(f"{path}: cannot read {topic} ({_why(exc)})") from None
            log_ns = np.array(logs, dtype=np.int64)
        return _flywheel(path, topic, msgtype, raw, log_ns, joint, meta, reader)


def _input_topic(path: Path, conns: list[tuple[str, str]], topic: str | None) -> tuple[str, str]:
    """The input topic (``read_flywheel``'s choice where none is named) and its type."""
    if topic is None:
        names = sorted({t for t, ty in conns if ty in INPUT_TYPES})
        if "/flywheel/joint_states" in names:
            topic = "/flywheel/joint_states"
        elif len(names) == 1:
            topic = names[0]
        else:
            raise BagError(f"{path}: no single flywheel topic of type JointState or Float64 "
                           f"(found {names or 'none'}); name one with --input-topic")
    types = [ty for t, ty in conns if t == topic]
    if not types:
        raise BagError(f"{path}: no topic {topic} (topics: {sorted({t for t, _ in conns})})")
    if types[0] not in INPUT_TYPES:
        raise BagError(f"{path}: topic {topic} is {types[0]}, expected {' or '.join(INPUT_TYPES)}")
    return topic, types[0]


def _flywheel(path: Path, topic: str, msgtype: str, raw: list[bytes], log_ns: np.ndarray,
              joint: str, meta: dict[str, Any], reader: Any) -> FlywheelInput:
    if not raw:
        raise BagError(f"{path}: topic {topic} has no messages")
    t, w, ok, skipped = _decode(reader, msgtype, raw, log_ns, joint)
    # ok: decoded samples (a NaN speed is kept for the input gate to count)
    if not ok.any():
        raise BagError(f"{path}: topic {topic} has no usable sample ({skipped})")
    return FlywheelInput(topic, msgtype, t[ok], w[ok], log_ns, raw, bag_qos(path, topic, meta),
                         skipped)


def _decode(reader: Any, msgtype: str, raw: list[bytes], logs: np.ndarray,
            joint: str) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict[str, int]]:
    """Stamps (int64 ns), speeds and which messages gave a sample; the vectorised path
    first, rosbags after (the bag's ``reader``, or where it is None, the Jazzy type store:
    the same definitions of these two types)."""
    skipped = {"wrong_joint": 0, "empty_velocity": 0, "undecodable": 0}
    if msgtype == FLOAT64:
        ok = np.array([len(r) == 12 and r[:2] == b"\x00\x01" for r in raw])
        w = np.full(len(raw), np.nan)
        if ok.any():
            w[ok] = np.frombuffer(b"".join(r[4:] for r, k in zip(raw, ok, strict=True) if k), "<f8")
        skipped["undecodable"] = int((~ok).sum())
        return logs, w, ok, skipped
    t, w, status = decode_joint_velocity(raw, joint)
    skipped["wrong_joint"] = int((status == 1).sum())
    skipped["empty_velocity"] = int((status == 2).sum())
    deserialize = reader.deserialize if reader is not None else _jazzy_deserialize
    for i in np.flatnonzero(status == 3):  # other layouts: the general decoder
        try:
            msg = deserialize(raw[i], msgtype)
        except Exception:  # a message that does not decode as its type
            skipped["undecodable"] += 1
            continue
        if joint not in msg.name:
            skipped["wrong_joint"] += 1
        elif len(msg.velocity) <= list(msg.name).index(joint):
            skipped["empty_velocity"] += 1
        else:
            t[i] = int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)
            w[i] = float(msg.velocity[list(msg.name).index(joint)])
            status[i] = 0
    return t, w, status == 0, skipped




def _jazzy_deserialize(raw: bytes, msgtype: str) -> Any:
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_JAZZY).deserialize_cdr(raw, msgtype)


def bag_summary(path: str | Path) -> dict[str, Any]:
    """What ``ros2 bag info`` shows, as a mapping."""
    path = Path(path)
    with open_bag(path) as reader:
        topics = [{"topic": c.topic, "type": c.msgtype, "count": c.msgcount,
                   "serialization_format": "cdr"} for c in reader.connections]
        start, end = reader.start_time, reader.end_time - 1  # rosbags: end is exclusive
        count = reader.message_count
    meta = read_metadata(path)
    files = bag_files(meta)
    size = sum((path / f).stat().st_size for f in files if (path / f).is_file())
    return {
        "files": files, "bag_size_bytes": size, "storage_id": meta.get("storage_identifier"),
        "ros_distro": meta.get("ros_distro", "unknown"), "version": meta.get("version"),
        "duration_s": (end - start) * 1e-9 if count else 0.0, "start_ns": start if count else 0,
        "end_ns": end if count else 0, "messages": count, "topics": topics,
        "custom_data": meta.get("custom_data") or {},
    }


HUB_TOPIC = "/clutch_hub/joint_states"
HUB_JOINT = "clutch_hub_joint"


def read_hub(path: str | Path, topic: str | None = None,
             joint: str = HUB_JOINT) -> FlywheelInput | None:
    """The measured clutch-hub speed of a bag, read as ``read_flywheel`` reads the flywheel
    (JointState velocity of ``joint`` by header stamp, or Float64 in rad/s by log time).
    Without ``topic``: ``/clutch_hub/joint_states`` (under any namespace) if the bag has
    it, else None: the measured speed is optional. A named topic must exist."""
    if topic is None:
        path = Path(path)
        check_bag_dir(path)
        fast = fast_connections(path)
        if fast is None:
            with open_bag(path) as reader:
                conns = [(c.topic, c.msgtype) for c in reader.connections]
        else:
            conns = fast[1]
        names = sorted({t for t, _ in conns if t == HUB_TOPIC or t.endswith(HUB_TOPIC)})
        if not names:
            return None
        topic = names[0]
    return read_flywheel(path, topic, joint)
