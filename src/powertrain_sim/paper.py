"""Published values of Li & Singh (2015) that the project compares against (no parameters:
the paper gives none). Table 1's modal targets live in config/table1_targets.yaml."""

from __future__ import annotations

#: Table 2: the measured start-up and the paper's 4DOF model (rpm, s).
TABLE2: dict[str, dict[str, float]] = {
    "experiment": {"theta01_dot_max_rpm": 299.0, "theta01_dot_min_rpm": -215.0,
                   "theta01_dot_pp_rpm": 513.0, "t_max_s": 0.44},
    "paper_model": {"theta01_dot_max_rpm": 298.0, "theta01_dot_min_rpm": -232.0,
                    "theta01_dot_pp_rpm": 531.0, "t_max_s": 0.44},
}

#: The paper's start-up metrics window (s), Sec. 5.
STARTUP_WINDOW: tuple[float, float] = (0.0, 1.5)
