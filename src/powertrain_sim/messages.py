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

from .bag.cdr import JointStateLayout, encode_float64_rows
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
    ns = stamps_ns(fr[:, F.T]) + int(t_offset_ns)
    joints, clutch, mesh = np.empty((m, 10)), np.empty((m, 3)), np.empty((m, 6))
    _field_values(fr, params.r_hi, params.r_ho, params.r_ui, params.r_uo, joints, clutch, mesh)
    rows = {
        "driveline/joint_states": _JOINTS.rows_from_values(ns, joints),
        "driveline/clutch": _CLUTCH.rows_from_values(ns, clutch),
        "driveline/gear_mesh": _MESH.rows_from_values(ns, mesh),
        "driveline/metrics/theta01_dot_pp": encode_float64_rows(pp),
        "driveline/metrics/rattle_23": encode_float64_rows(r23),
        "driveline/metrics/rattle_34": encode_float64_rows(r34),
    }
    return OutputMessages(ns, rows)


@njit(cache=True, error_model="numpy")
def _field_values(fr: np.ndarray, r_hi: float, r_ho: float, r_ui: float, r_uo: float,
                  joints: np.ndarray, clutch: np.ndarray, mesh: np.ndarray) -> None:
    """The JointState arrays of each frame row, in field order (position, velocity, effort).
    One compiled pass: the live node encodes single rows, where numpy's per-call cost would
    exceed the arithmetic many times over."""
    for i in range(fr.shape[0]):
        # absolute angles from the elastic coordinates (models/frame.py)
        th1 = fr[i, F.THETA0] - fr[i, F.THETA01]
        th2 = th1 - fr[i, F.THETA12]
        th3 = (fr[i, F.DELTA23] - r_hi * th2) / r_ho
        th4 = (fr[i, F.DELTA34] - r_ui * th3) / r_uo
        joints[i, 0], joints[i, 1], joints[i, 2], joints[i, 3], joints[i, 4] = (
            fr[i, F.THETA0], th1, th2, th3, th4)
        for k, col in enumerate((F.OMEGA0, F.OMEGA1, F.OMEGA2, F.OMEGA3, F.OMEGA4)):
            joints[i, 5 + k] = fr[i, col]
        clutch[i, 0] = fr[i, F.THETA01]
        clutch[i, 1] = fr[i, F.OMEGA0] - fr[i, F.OMEGA1]  # dtheta01
        clutch[i, 2] = fr[i, F.T01]
        mesh[i, 0], mesh[i, 1] = fr[i, F.DELTA23], fr[i, F.DELTA34]
        mesh[i, 2] = r_hi * fr[i, F.OMEGA2] + r_ho * fr[i, F.OMEGA3]  # d(delta23)/dt
        mesh[i, 3] = r_ui * fr[i, F.OMEGA3] + r_uo * fr[i, F.OMEGA4]  # d(delta34)/dt
        mesh[i, 4], mesh[i, 5] = fr[i, F.F23], fr[i, F.F34]
