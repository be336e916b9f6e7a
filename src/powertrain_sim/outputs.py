"""The one output schema: the estimator's outputs as ROS 2 messages (CDR bytes) for the
bag writer and the node, and the same topics read back from a bag as model frames. No
rclpy needed: the bytes come from ``bag.cdr``'s vectorised encoder.

driveline/joint_states (sensor_msgs/JointState): flywheel, clutch_hub, input_shaft,
    countershaft, output_gear; position (rad), velocity (rad/s)
driveline/clutch (sensor_msgs/JointState): clutch_damper; position theta01 (rad),
    velocity dtheta01 (rad/s), effort T01 (N m)
driveline/gear_mesh (sensor_msgs/JointState): headset_mesh, unloaded_mesh; position
    delta (m), velocity (m/s), effort elastic mesh force (N)
driveline/metrics/theta01_dot_pp (std_msgs/Float64): running peak-to-peak of dtheta01 (rad/s)
driveline/metrics/rattle_23, rattle_34 (std_msgs/Float64): running rattle, Eqs. (8)-(9) (%)
driveline/residuals (sensor_msgs/JointState, only where a measured hub speed arrives):
    joints clutch_hub_residual, clutch_hub_residual_rms; velocity = measured minus
    estimated hub speed omega1, and its windowed RMS (rad/s); position zeros, no effort;
    stamped with the measured sample's stamp (``signals.residuals``)
driveline/uncertainty (sensor_msgs/JointState, observer mode only, one per frame): the
    state's one-sigma (the ensemble's standard deviation, ``Block.std``); joints
    clutch_damper (position theta01 rad, velocity dtheta01 rad/s, effort T01 N m),
    hub_shaft (position theta12 rad), headset_mesh and unloaded_mesh (position delta m,
    effort elastic mesh force N), clutch_hub, input_shaft, countershaft, output_gear
    (velocity omega1..omega4 rad/s); NaN where the ensemble gives no sigma (absolute angles
    and mesh speeds need covariances it does not publish). The flywheel is measured: none.

Every message of a frame carries the frame's stamp (``Block.stamps_ns``), so the three
JointState topics together give every frame column back (``read_driveline``). Topics are
matched by their relative name, so a namespaced recording reads the same. The fixed layouts
the project writes are decoded vectorised (``cdr.decode_joint_states``), anything else
through rosbags.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ._jit import njit
from .bag import BagError, bag_summary, open_bag
from .bag.cdr import ENCAPSULATION, JointStateLayout, decode_joint_states, write_stamp
from .bag.reader import _why, scan_topics
from .estimator import Block, Residuals, model_origin_ns
from .models import frame as F
from .params import DrivelineParams

JOINT_STATE = "sensor_msgs/msg/JointState"
FLOAT64 = "std_msgs/msg/Float64"
JOINTS = ("flywheel", "clutch_hub", "input_shaft", "countershaft", "output_gear")

#: Output topics (relative names) and their types, in publishing order.
OUTPUT_TOPICS: tuple[tuple[str, str], ...] = (
    ("driveline/joint_states", JOINT_STATE),
    ("driveline/clutch", JOINT_STATE),
    ("driveline/gear_mesh", JOINT_STATE),
    ("driveline/metrics/theta01_dot_pp", FLOAT64),
    ("driveline/metrics/rattle_23", FLOAT64),
    ("driveline/metrics/rattle_34", FLOAT64),
)

#: the residuals of a measured hub speed (not one message per frame: one per measured sample)
RESIDUALS_TOPIC = ("driveline/residuals", JOINT_STATE)
RESIDUAL_JOINTS = ("clutch_hub_residual", "clutch_hub_residual_rms")

#: the observer's one-sigma of the state, one message per frame (see the module doc)
UNCERTAINTY_TOPIC = ("driveline/uncertainty", JOINT_STATE)
UNCERTAINTY_JOINTS = ("clutch_damper", "hub_shaft", "headset_mesh", "unloaded_mesh",
                      "clutch_hub", "input_shaft", "countershaft", "output_gear")

CLUTCH, MESH = ("clutch_damper",), ("headset_mesh", "unloaded_mesh")
JOINT_TOPICS = {"driveline/joint_states": JOINTS, "driveline/clutch": CLUTCH,
                "driveline/gear_mesh": MESH}
METRIC_TOPICS = ("driveline/metrics/theta01_dot_pp", "driveline/metrics/rattle_23",
                 "driveline/metrics/rattle_34")

_JOINTS = JointStateLayout.build(JOINTS, with_effort=False)
_CLUTCH = JointStateLayout.build(CLUTCH)
_MESH = JointStateLayout.build(MESH)
_FLOAT64 = ENCAPSULATION + bytes(8)
_RESIDUALS = JointStateLayout.build(RESIDUAL_JOINTS, with_effort=False)
_UNCERTAINTY = JointStateLayout.build(UNCERTAINTY_JOINTS)
#: frame columns of each joint's (position, velocity, effort) sigma; -1: none (NaN)
_UNC_COLS = np.array([[F.THETA01, F.OMEGA1, F.T01], [F.THETA12, -1, -1],
                      [F.DELTA23, -1, F.F23], [F.DELTA34, -1, F.F34],
                      [-1, F.OMEGA1, -1], [-1, F.OMEGA2, -1], [-1, F.OMEGA3, -1],
                      [-1, F.OMEGA4, -1]])
#: the same columns in the uncertainty layout's order: positions, velocities, efforts
_UNC_GATHER = _UNC_COLS.T.reshape(-1)


def encode_residuals(res: Residuals) -> np.ndarray:
    """``driveline/residuals`` messages, one per residual, as rows of an (m, size) uint8
    array (``bytes(row)`` each)."""
    m = res.size
    return _RESIDUALS.encode_rows(res.stamps_ns, np.zeros((m, 2)),
                                  np.column_stack([res.residual, res.rms]))


def encode_uncertainty(stamps: np.ndarray, std: np.ndarray) -> np.ndarray:
    """``driveline/uncertainty`` messages of frames with per-column sigmas ``std`` (m, NCOL)
    stamped ``stamps`` (int64 ns), as rows of an (m, size) uint8 array. The sigma of
    dtheta01 is omega1's: omega0 is the measured input."""
    sd = np.asarray(std, dtype=np.float64)
    padded = np.empty((sd.shape[0], sd.shape[1] + 1))
    padded[:, :-1] = sd
    padded[:, -1] = np.nan  # column -1
    # one gather, the layout's arrays side by side (the node encodes one row at a time)
    return _UNCERTAINTY.rows_from_values(np.asarray(stamps, dtype=np.int64), padded[:, _UNC_GATHER])


def read_uncertainty(path: str | Path) -> tuple[np.ndarray, np.ndarray] | None:
    """The ``driveline/uncertainty`` of a bag: stamps (int64 ns) and the sigmas as frame
    columns (m, NCOL; NaN where none is published), in stamp order; None where it has none."""
    got = _joint_topic(path, UNCERTAINTY_TOPIC[0], UNCERTAINTY_JOINTS)
    if got is None:
        return None
    js, rows = got
    std = np.full((rows.size, F.NCOL), np.nan)
    for k, values in enumerate((js.position, js.velocity, js.effort)):
        for j, col in enumerate(_UNC_COLS[:, k].tolist()):
            if col >= 0:
                std[:, col] = values[rows, j]
    return js.stamps_ns[rows], std


def read_residuals(path: str | Path) -> Residuals | None:
    """The ``driveline/residuals`` of a bag (None where it has none)."""
    got = _joint_topic(path, RESIDUALS_TOPIC[0], RESIDUAL_JOINTS)
    if got is None:
        return None
    js, rows = got
    return Residuals(js.stamps_ns[rows], js.velocity[rows, 0], js.velocity[rows, 1])


def _joint_topic(path: str | Path, name: str, joints: tuple[str, ...]) -> tuple[Any, np.ndarray] | None:
    """A JointState topic of a bag decoded for ``joints``, and the indices of its decodable
    messages in stamp order; None where the bag has no such topic."""
    with open_bag(path) as reader:
        topic = _topic(reader, name)
        if topic is None:
            return None
        _, msgs = _raw(reader, Path(path), [topic])[topic]
    js = decode_joint_states(msgs, joints)
    ok = np.flatnonzero(js.ok)
    return js, ok[np.argsort(js.stamps_ns[ok], kind="stable")]

# The six messages of one sample lie side by side in one uint8 row (OUTPUT_TOPICS order):
# the row template, where each message starts, where its stamp goes (JointStates only) and
# where each of the 22 values goes (joints 10, clutch 3, mesh 6, metrics 3).
_TEMPLATES = (_JOINTS.template, _CLUTCH.template, _MESH.template, _FLOAT64, _FLOAT64, _FLOAT64)
_STARTS = np.cumsum([0, *(len(t) for t in _TEMPLATES)])
_ROW = np.frombuffer(b"".join(_TEMPLATES), dtype=np.uint8)
_SPANS = {name: (int(a), int(b)) for (name, _), a, b in zip(OUTPUT_TOPICS, _STARTS[:-1], _STARTS[1:],
                                                              strict=True)}
_STAMPS = _STARTS[:3] + 4
_DEST = np.array([a + int(start) + 8 * k
                  for lay, start in zip((_JOINTS, _CLUTCH, _MESH), _STARTS[:3], strict=True)
                  for a in lay.fields if a is not None for k in range(lay.n)]
                 + [int(start) + 4 for start in _STARTS[3:6]], dtype=np.int64)


@dataclass(frozen=True)
class OutputMessages:
    """CDR payloads per output topic, all stamped with ``stamps_ns``: one message per row
    of each (m, size) uint8 array (``messages(topic)`` gives them as bytes)."""

    stamps_ns: np.ndarray
    out: np.ndarray  # (m, all six messages side by side) uint8

    @property
    def rows(self) -> dict[str, np.ndarray]:
        """Each topic's (m, size) uint8 array."""
        return {name: self.topic_rows(name) for name, _ in OUTPUT_TOPICS}

    def topic_rows(self, topic: str) -> np.ndarray:
        a, b = _SPANS[topic]
        return self.out[:, a:b]

    def messages(self, topic: str) -> list[bytes]:
        """The CDR payloads of ``topic``, one bytes object per frame."""
        a, b = _SPANS[topic]
        out = self.out
        if out.shape[0] == 1:  # the live node's usual block: no view to make
            return [out[0, a:b].tobytes()]
        return [row.tobytes() for row in out[:, a:b]]

    def row_messages(self, i: int = 0) -> list[bytes]:
        """Row i's message of every topic, in ``OUTPUT_TOPICS`` order (cut from one copy)."""
        row = self.out[i].tobytes()
        return [row[a:b] for a, b in _SPANS.values()]


def stamps_ns(t: np.ndarray) -> np.ndarray:
    """Model time (s) to integer nanoseconds, rounded."""
    return np.rint(np.asarray(t, dtype=np.float64) * 1e9).astype(np.int64)


def encode_block(block: Block, params: DrivelineParams) -> OutputMessages:
    """Every output message of an estimator block, stamped with ``block.stamps_ns``."""
    return encode_outputs(block.published, block.theta01_dot_pp, block.rattle_23,
                          block.rattle_34, params, block.stamps_ns)


def encode_outputs(published: np.ndarray, pp: np.ndarray, r23: np.ndarray, r34: np.ndarray,
                   params: DrivelineParams, stamps: np.ndarray) -> OutputMessages:
    """Messages of frames ``published`` with running metrics, stamped ``stamps`` (int64 ns)."""
    fr = np.ascontiguousarray(published, dtype=np.float64)
    m = fr.shape[0]
    out = np.empty((m, _ROW.size), dtype=np.uint8)
    ns = np.ascontiguousarray(stamps, dtype=np.int64)
    # contiguous copies: numba compiles once per array layout, and a metrics column is
    # strided except when it has one row (a second compilation in mid-stream, ~1 s)
    c = np.ascontiguousarray
    _encode_rows(fr, c(pp, dtype=np.float64), c(r23, dtype=np.float64), c(r34, dtype=np.float64),
                 params.r_hi, params.r_ho, params.r_ui, params.r_uo, _ROW, _STAMPS, _DEST, out, ns)
    return OutputMessages(ns, out)


@njit(cache=True, error_model="numpy")
def _encode_rows(fr: np.ndarray, pp: np.ndarray, r23: np.ndarray, r34: np.ndarray, r_hi: float,
                 r_ho: float, r_ui: float, r_uo: float, row: np.ndarray, stamps: np.ndarray,
                 dest: np.ndarray, out: np.ndarray, ns: np.ndarray) -> None:
    """Every output message of each frame in one compiled pass (the live node encodes
    single rows, where numpy's per-call cost would exceed the arithmetic many times over)."""
    v = np.empty(dest.size)
    vb = v.view(np.uint8)
    for i in range(fr.shape[0]):
        out[i, :] = row
        for a in stamps:
            write_stamp(out[i], a, ns[i])
        # absolute angles from the elastic coordinates (models/frame.py)
        th1 = fr[i, F.THETA0] - fr[i, F.THETA01]
        th2 = th1 - fr[i, F.THETA12]
        th3 = (fr[i, F.DELTA23] - r_hi * th2) / r_ho
        th4 = (fr[i, F.DELTA34] - r_ui * th3) / r_uo
        v[0], v[1], v[2], v[3], v[4] = fr[i, F.THETA0], th1, th2, th3, th4  # joints: position
        v[5], v[6], v[7] = fr[i, F.OMEGA0], fr[i, F.OMEGA1], fr[i, F.OMEGA2]  # velocity
        v[8], v[9] = fr[i, F.OMEGA3], fr[i, F.OMEGA4]
        v[10] = fr[i, F.THETA01]  # clutch: theta01, dtheta01, T01
        v[11] = fr[i, F.OMEGA0] - fr[i, F.OMEGA1]
        v[12] = fr[i, F.T01]
        v[13], v[14] = fr[i, F.DELTA23], fr[i, F.DELTA34]  # mesh: delta, d(delta)/dt, force
        v[15] = r_hi * fr[i, F.OMEGA2] + r_ho * fr[i, F.OMEGA3]
        v[16] = r_ui * fr[i, F.OMEGA3] + r_uo * fr[i, F.OMEGA4]
        v[17], v[18] = fr[i, F.F23], fr[i, F.F34]
        v[19], v[20], v[21] = pp[i], r23[i], r34[i]  # metrics (std_msgs/Float64)
        for k in range(dest.size):
            out[i, dest[k]: dest[k] + 8] = vb[8 * k: 8 * k + 8]


# --- the outputs read back from a bag --------------------------------------------------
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
        """The input counts the recorder stored, if the bag says."""
        text = self.custom_data.get("powertrain_sim.input_counts")
        return json.loads(text) if text else None


def has_driveline(path: str | Path, prefix: str = "") -> bool:
    """Whether a bag holds the estimator's outputs (else it is a bare input bag); with
    ``prefix`` (``truth/``) the outputs under that prefix."""
    with open_bag(path) as reader:
        return all(_topic(reader, name, prefix) is not None for name in JOINT_TOPICS)


def _topic(reader: Any, name: str, prefix: str = "") -> str | None:
    """The topic of relative name ``prefix + name`` (under any namespace). Without a prefix,
    topics under ``truth/`` (a truth bag's true states, ``truth.py``) are not outputs."""
    want = prefix + name
    found = sorted({c.topic for c in reader.connections
                    if (c.topic.lstrip("/") == want or c.topic.endswith("/" + want))
                    and (prefix or not (c.topic.lstrip("/").startswith("truth/")
                                        or "/truth/" in c.topic))})
    return found[0] if found else None


def read_driveline(path: str | Path, prefix: str = "") -> DrivelineRecording:
    """The recording's frames (with ``prefix``: of the outputs under it, e.g. a truth bag's
    ``truth/``); BagError if a topic is missing, empty or the stamps disagree."""
    path = Path(path)
    arrays: dict[str, tuple[np.ndarray, ...]] = {}
    running: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    with open_bag(path) as reader:
        topics = {name: _topic(reader, name, prefix) for name in (*JOINT_TOPICS, *METRIC_TOPICS)}
        for name in JOINT_TOPICS:
            if topics[name] is None:
                raise BagError(f"{path}: no topic {name} (not a driveline recording)")
        raw = _raw(reader, path, [t for t in topics.values() if t is not None])
        for name, joints in JOINT_TOPICS.items():
            topic = topics[name]
            assert topic is not None  # a missing one raised above
            msgs = raw[topic][1]
            js = decode_joint_states(msgs, joints)
            for i in np.flatnonzero(~js.ok).tolist():  # another layout: the general decoder
                _general(reader, path, topic, msgs[i], joints, js, i)
            arrays[name] = (js.stamps_ns, js.position, js.velocity, js.effort)
        for name in METRIC_TOPICS:
            if (topic := topics[name]) is not None:
                logs, msgs = raw[topic]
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
    t0_ns = model_origin_ns(ns[order[0]])  # the estimator's model-time origin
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


def _raw(reader: Any, path: Path, topics: list[str]) -> dict[str, tuple[np.ndarray, list[bytes]]]:
    """Log times (int64 ns) and raw messages of several topics, in one pass over the bag
    (``bag/mcapscan.py``'s fast path where it applies, else rosbags' reader)."""
    fast = scan_topics(path, topics)
    if fast is not None:
        return {t: (logs, raw) for t, (raw, logs) in fast.items()}
    conns = [c for c in reader.connections if c.topic in topics]
    out: dict[str, tuple[list[int], list[bytes]]] = {t: ([], []) for t in topics}
    try:
        for conn, log_ns, data in reader.messages(connections=conns):
            logs, raw = out[conn.topic]
            logs.append(log_ns)
            raw.append(bytes(data))
    except Exception as exc:
        raise BagError(f"{path}: cannot read {', '.join(topics)} ({_why(exc)})") from None
    return {t: (np.array(logs, dtype=np.int64), raw) for t, (logs, raw) in out.items()}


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
