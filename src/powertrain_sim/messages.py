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
    fr = published
    ns = stamps_ns(fr[:, F.T]) + int(t_offset_ns)
    th = F.angles(fr, params.r_hi, params.r_ho, params.r_ui, params.r_uo)
    pos = np.column_stack([fr[:, F.THETA0], th])
    vel = fr[:, [F.OMEGA0, F.OMEGA1, F.OMEGA2, F.OMEGA3, F.OMEGA4]]
    d23 = params.r_hi * fr[:, F.OMEGA2] + params.r_ho * fr[:, F.OMEGA3]
    d34 = params.r_ui * fr[:, F.OMEGA3] + params.r_uo * fr[:, F.OMEGA4]
    rows = {
        "driveline/joint_states": _JOINTS.encode_rows(ns, pos, vel),
        "driveline/clutch": _CLUTCH.encode_rows(ns, fr[:, [F.THETA01]], F.dtheta01(fr)[:, None],
                                                fr[:, [F.T01]]),
        "driveline/gear_mesh": _MESH.encode_rows(ns, fr[:, [F.DELTA23, F.DELTA34]],
                                                 np.column_stack([d23, d34]), fr[:, [F.F23, F.F34]]),
        "driveline/metrics/theta01_dot_pp": encode_float64_rows(pp),
        "driveline/metrics/rattle_23": encode_float64_rows(r23),
        "driveline/metrics/rattle_34": encode_float64_rows(r34),
    }
    return OutputMessages(ns, rows)
