"""The estimator's outputs as ROS 2 messages (CDR bytes), shared by the bag writer and
the node. No rclpy needed: the bytes come from ``bag.cdr``'s vectorised encoder.

driveline/joint_states (sensor_msgs/JointState): flywheel, clutch_hub, input_shaft,
    countershaft, output_gear; position (rad), velocity (rad/s)
driveline/clutch (sensor_msgs/JointState): clutch_damper; position theta01 (rad),
    velocity dtheta01 (rad/s), effort T01 (N m)
driveline/gear_mesh (sensor_msgs/JointState): headset_mesh, unloaded_mesh; position
    delta (m), velocity (m/s), effort elastic mesh force (N)
driveline/metrics/theta01_dot_pp (std_msgs/Float64): running peak-to-peak of dtheta01 (rad/s)
driveline/metrics/rattle_23, rattle_34 (std_msgs/Float64): running rattle, Eqs. (8)-(9) (%)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from .bag.cdr import ENCAPSULATION, JointStateLayout, write_stamp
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

_JOINTS = JointStateLayout.build(JOINTS, with_effort=False)
_CLUTCH = JointStateLayout.build(("clutch_damper",))
_MESH = JointStateLayout.build(("headset_mesh", "unloaded_mesh"))
_FLOAT64 = ENCAPSULATION + bytes(8)

# The six messages of one sample lie side by side in one uint8 row (OUTPUT_TOPICS order):
# the row template, where each message starts, where its stamp goes (JointStates only) and
# where each of the 22 values goes (joints 10, clutch 3, mesh 6, metrics 3).
_TEMPLATES = (_JOINTS.template, _CLUTCH.template, _MESH.template, _FLOAT64, _FLOAT64, _FLOAT64)
_STARTS = np.cumsum([0, *(len(t) for t in _TEMPLATES)])
_ROW = np.frombuffer(b"".join(_TEMPLATES), dtype=np.uint8)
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
    rows: dict[str, np.ndarray]

    def messages(self, topic: str) -> list[bytes]:
        return [row.tobytes() for row in self.rows[topic]]


def stamps_ns(t: np.ndarray) -> np.ndarray:
    """Model time (s) to integer nanoseconds, rounded."""
    return np.rint(np.asarray(t, dtype=np.float64) * 1e9).astype(np.int64)


def encode_outputs(published: np.ndarray, pp: np.ndarray, r23: np.ndarray, r34: np.ndarray,
                   params: DrivelineParams, t_offset_ns: int = 0) -> OutputMessages:
    """Messages of a block of frames; stamps = model time + ``t_offset_ns``."""
    fr = np.ascontiguousarray(published, dtype=np.float64)
    m = fr.shape[0]
    out, ns = np.empty((m, _ROW.size), dtype=np.uint8), np.empty(m, dtype=np.int64)
    # contiguous copies: numba compiles once per array layout, and a metrics column is
    # strided except when it has one row (a second compilation in mid-stream, ~1 s)
    c = np.ascontiguousarray
    _encode_rows(fr, c(pp, dtype=np.float64), c(r23, dtype=np.float64), c(r34, dtype=np.float64),
                 params.r_hi, params.r_ho, params.r_ui, params.r_uo, int(t_offset_ns), _ROW,
                 _STAMPS, _DEST, out, ns)
    rows = {name: out[:, a:b] for (name, _), a, b in zip(OUTPUT_TOPICS, _STARTS[:-1], _STARTS[1:],
                                                          strict=True)}
    return OutputMessages(ns, rows)


@njit(cache=True, error_model="numpy")
def _encode_rows(fr: np.ndarray, pp: np.ndarray, r23: np.ndarray, r34: np.ndarray, r_hi: float,
                 r_ho: float, r_ui: float, r_uo: float, t_offset_ns: int, row: np.ndarray,
                 stamps: np.ndarray, dest: np.ndarray, out: np.ndarray, ns: np.ndarray) -> None:
    """Every output message of each frame in one compiled pass (the live node encodes
    single rows, where numpy's per-call cost would exceed the arithmetic many times over)."""
    v = np.empty(dest.size)
    vb = v.view(np.uint8)
    for i in range(fr.shape[0]):
        out[i, :] = row
        ns[i] = np.int64(np.rint(fr[i, F.T] * 1e9)) + t_offset_ns  # as stamps_ns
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
