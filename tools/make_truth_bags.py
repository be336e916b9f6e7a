"""Regenerate the bundled truth bags (issue 14): three truth parameter sets, the hidden
parameters 20 % off config/truck_4dof.yaml, each measured by tooth-timing sensors.

    PYTHONPATH=src python tools/make_truth_bags.py

writes src/powertrain_sim/data/bags/truth_{a,b,c}/ (truth.yaml + the bag, through
``powertrain-sim synth vehicle``). Deterministic (seeded jitter).
"""

from __future__ import annotations

import re
import shutil
import sys
from pathlib import Path

from powertrain_sim.cli import main

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "src/powertrain_sim/data/config/truck_4dof.yaml"
BAGS = ROOT / "src/powertrain_sim/data/bags"
STAGES = ("phi_I_c", "phi_I_d", "phi_II_c", "phi_II_d")
HYST = ("H_I", "H_II_c", "H_II_d")
DRAG = ("T_D1", "T_D2", "T_D3")
#: factor per hidden parameter group: stage angles, K_II_c, Tp, H, C01, drag
SETS = {
    "truth_a": (1.2, 1.2, 1.2, 1.2, 1.2, 1.2),
    "truth_b": (0.8, 0.8, 0.8, 0.8, 0.8, 0.8),
    "truth_c": (1.2, 0.8, 1.2, 0.8, 1.2, 0.8),
}


def truth_yaml(factors: tuple[float, ...]) -> str:
    groups = (STAGES, ("K_II_c",), ("Tp",), HYST, ("C01",), DRAG)
    scale = {k: f for names, f in zip(groups, factors, strict=True) for k in names}
    out = ["# TRUTH parameter set for a truth bag (tools/make_truth_bags.py): config/truck_4dof.yaml",
           "# with the hidden parameters 20 % off (marked). Not a vehicle config to estimate with."]
    for line in CONFIG.read_text().splitlines():
        m = re.match(r"^(\w+):\s*([-+0-9.eE]+)(.*)$", line)
        if m and m.group(1) in scale:
            key, value = m.group(1), float(m.group(2))
            f = scale[key]
            out.append(f"{key}: {value * f:.6g}   # TRUTH: {f:g} x config ({value:g})")
        else:
            out.append(line)
    return "\n".join(out) + "\n"


def build() -> int:
    for i, (name, factors) in enumerate(SETS.items()):
        folder = BAGS / name
        if folder.exists():
            shutil.rmtree(folder)
        tmp = BAGS / f".{name}.yaml"
        tmp.write_text(truth_yaml(factors))
        rc = main(["synth", "vehicle", "--truth", str(tmp), "--out", str(folder), "--seed",
                   str(10 * i)])
        if rc:
            return rc
        tmp.rename(folder / "truth.yaml")
    return 0


if __name__ == "__main__":
    sys.exit(build())
