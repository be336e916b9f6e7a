"""Reading the estimator's outputs back from a bag as model frames (``models/frame.py``).

A bag written by ``estimate`` or the node holds ``driveline/joint_states`` (absolute
angles and speeds), ``driveline/clutch`` (theta01, dtheta01, T01) and
``driveline/gear_mesh`` (delta, ddelta, force of both meshes), all with the same stamps;
together they give every frame column back. Topics are matched by their relative name,
so a namespaced recording reads the same. The fixed layouts the project writes are
decoded vectorised (``cdr.decode_joint_states``), anything else through rosbags.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..messages import JOINTS
from ..models import frame as F
from .cdr import decode_joint_states
from .errors import BagError
from .reader import _why, bag_summary, open_bag

CLUTCH, MESH = ("clutch_damper",), ("headset_mesh", "unloaded_mesh")
JOINT_TOPICS = {"driveline/joint_states": JOINTS, "driveline/clutch": CLUTCH,
                "driveline/gear_mesh": MESH}
METRIC_TOPICS = ("driveline/metrics/theta01_dot_pp", "driveline/metrics/rattle_23",
                 "driveline/metrics/rattle_34")


@dataclass(frozen=True)
class DrivelineRecording:
    """Frames of a recording on the time axis ``t`` = stamp - ``t0_ns`` (s), the running
    metric topics (their stamps on the same axis), and the bag's ``custom_data``."""

    frames: np.ndarray
    t0_ns: int
    running: dict[str, tuple[np.ndarray, np.ndarray]]
    custom_data: dict[str, str]

    @property
    def params(self) -> dict[str, float] | None:
        """The parameter set the recording was made with, if the bag says."""
        text = self.custom_data.get("powertrain_sim.params")
        return json.loads(text) if text else None

    @property
    def input_counts(self) -> dict[str, int] | None:
        text = self.custom_data.get("powertrain_sim.input_counts")
        return json.loads(text) if text else None


def has_driveline(path: str | Path) -> bool:
    """Whether a bag holds the estimator's outputs (else it is a bare input bag)."""
    with open_bag(path) as reader:
        return all(_topic(reader, name) is not None for name in JOINT_TOPICS)


def _topic(reader: Any, name: str) -> str | None:
    found = sorted({c.topic for c in reader.connections
                    if c.topic.lstrip("/") == name or c.topic.endswith("/" + name)})
    return found[0] if found else None


def read_driveline(path: str | Path) -> DrivelineRecording:
    """The recording's frames; BagError if a topic is missing, empty or the stamps disagree."""
    path = Path(path)
    arrays: dict[str, tuple[np.ndarray, ...]] = {}
    running: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    with open_bag(path) as reader:
        topics = {name: _topic(reader, name) for name in (*JOINT_TOPICS, *METRIC_TOPICS)}
        for name in JOINT_TOPICS:
            if topics[name] is None:
                raise BagError(f"{path}: no topic {name} (not a driveline recording)")
        raw = _raw(reader, path, [t for t in topics.values() if t is not None])
        for name, joints in JOINT_TOPICS.items():
            msgs = raw[topics[name]][1]
            js = decode_joint_states(msgs, joints)
            for i in np.flatnonzero(~js.ok):  # another layout: the general decoder
                _general(reader, path, topics[name], msgs[i], joints, js, i)
            arrays[name] = (js.stamps_ns, js.position, js.velocity, js.effort)
        for name in METRIC_TOPICS:
            if topics[name] is not None:
                logs, msgs = raw[topics[name]]
                ok = np.array([len(r) == 12 for r in msgs], dtype=bool)
                values = np.frombuffer(b"".join(r[4:] for r, k in zip(msgs, ok, strict=True) if k),
                                       "<f8")
                running[name.rsplit("/", 1)[1]] = (np.array(logs, dtype=np.int64)[ok], values)
    ns = arrays["driveline/joint_states"][0]
    if any(a[0].shape != ns.shape or np.any(a[0] != ns) for a in arrays.values()):
        raise BagError(f"{path}: the driveline topics' stamps disagree (a partial recording?)")
    if ns.size == 0:
        raise BagError(f"{path}: no driveline messages")
    order = np.argsort(ns, kind="stable")
    t0_ns = int(ns[order[0]] // 1_000_000_000 * 1_000_000_000)  # estimate's model-time origin
    _, pos, vel, _ = (a[order] for a in arrays["driveline/joint_states"])
    _, th01, _, t01 = (a[order] for a in arrays["driveline/clutch"])
    _, dl, _, force = (a[order] for a in arrays["driveline/gear_mesh"])
    fr = np.empty((ns.size, F.NCOL))
    fr[:, F.T] = (ns[order] - t0_ns) * 1e-9
    fr[:, F.THETA0], fr[:, F.OMEGA0] = pos[:, 0], vel[:, 0]
    fr[:, F.THETA01] = th01[:, 0]
    fr[:, F.THETA12] = pos[:, 1] - pos[:, 2]
    fr[:, [F.DELTA23, F.DELTA34]] = dl
    fr[:, [F.OMEGA1, F.OMEGA2, F.OMEGA3, F.OMEGA4]] = vel[:, 1:]
    fr[:, F.T01] = t01[:, 0]
    fr[:, [F.F23, F.F34]] = force
    running = {k: ((s - t0_ns) * 1e-9, v) for k, (s, v) in running.items()}
    return DrivelineRecording(fr, t0_ns, running, bag_summary(path)["custom_data"])


def _raw(reader: Any, path: Path, topics: list[str]) -> dict[str, tuple[list[int], list[bytes]]]:
    """Log times and raw messages of several topics, in one pass over the bag."""
    conns = [c for c in reader.connections if c.topic in topics]
    out: dict[str, tuple[list[int], list[bytes]]] = {t: ([], []) for t in topics}
    try:
        for conn, log_ns, data in reader.messages(connections=conns):
            logs, raw = out[conn.topic]
            logs.append(log_ns)
            raw.append(bytes(data))
    except Exception as exc:
        raise BagError(f"{path}: cannot read {', '.join(topics)} ({_why(exc)})") from None
    return out


def _general(reader: Any, path: Path, topic: str, raw: bytes, joints: tuple[str, ...],
             js: Any, i: int) -> None:
    """One message through rosbags into row i of ``js`` (joints looked up by name)."""
    try:
        msg = reader.deserialize(raw, "sensor_msgs/msg/JointState")
        names = list(msg.name)
        cols = [names.index(j) for j in joints]
    except Exception as exc:
        raise BagError(f"{path}: {topic}: undecodable message ({_why(exc)})") from None
    js.stamps_ns[i] = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
    for out, values in zip((js.position, js.velocity, js.effort),
                           (msg.position, msg.velocity, msg.effort), strict=True):
        if len(values) == len(names):
            out[i] = np.asarray(values)[cols]
