"""The model's output record: one row per output instant, the same for every model.

Columns (SI): time t (s); flywheel angle theta0 (rad) and speed omega0 (rad/s), the input;
the elastic coordinates theta01 = theta0 - theta1, theta12 = theta1 - theta2 (rad),
delta23 = theta2 r_hi + theta3 r_ho, delta34 = theta3 r_ui + theta4 r_uo (m);
the inertia speeds omega1..omega4 (rad/s); the clutch torque T01 (N m) and the elastic
mesh forces F23, F34 (N). Absolute angles theta1..theta4 follow from these (as
``messages.encode_outputs`` computes them).
"""

from __future__ import annotations

import numpy as np

COLUMNS: tuple[str, ...] = (
    "t", "theta0", "omega0",
    "theta01", "theta12", "delta23", "delta34",
    "omega1", "omega2", "omega3", "omega4",
    "T01", "F23", "F34",
)
NCOL = len(COLUMNS)
(T, THETA0, OMEGA0, THETA01, THETA12, DELTA23, DELTA34,
 OMEGA1, OMEGA2, OMEGA3, OMEGA4, T01, F23, F34) = range(NCOL)


def dtheta01(frames: np.ndarray) -> np.ndarray:
    """Clutch relative speed dtheta01 = omega0 - omega1 (rad/s)."""
    return frames[:, OMEGA0] - frames[:, OMEGA1]


def joined(parts: list[np.ndarray]) -> np.ndarray:
    """Frame rows of the parts in order; one part is returned as it is (no copy)."""
    if len(parts) == 1:
        return parts[0]
    return np.concatenate(parts) if parts else np.empty((0, NCOL))


#: Metric record of one output interval, accumulated at every integrator substep end in
#: (previous output instant, this one] (signals/metrics.py, docs/model.md): the count of
#: substep ends, the largest and smallest dtheta01 (rad/s) with their times (s, first
#: occurrence), the sums of squared departures from nominal contact of the pairs 2-3 and
#: 3-4 (m^2) and the counts of substep ends off the nominal flank.
SUB_COLUMNS: tuple[str, ...] = (
    "n", "w_max", "t_w_max", "w_min", "t_w_min", "sq23", "sq34", "loss23", "loss34",
)
NSUB = len(SUB_COLUMNS)
(SUB_N, SUB_MAX, SUB_TMAX, SUB_MIN, SUB_TMIN, SUB_SQ23, SUB_SQ34, SUB_LOSS23,
 SUB_LOSS34) = range(NSUB)
