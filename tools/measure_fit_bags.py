"""The fit goal on the bundled truth bags (docs/performance.md, "Fitting: the truth bags").

For each of bags/truth_a, _b, _c: the base is the bag's truth.yaml with ``FREE`` at the
bundled config's values (the truth has them 20 % off; its other 10 parameters, also off the
config, are given), fitted through the bag's speed sensors (``fit.sensed``) over 0 to T1 s,
with the wheels' phases assumed as given (the synthesiser's are 0). Prints JSON lines.

    nice -n 15 .venv/bin/python tools/measure_fit_bags.py [T1 ...] [--phases F H] [--skip S]
        [--bags ...]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from powertrain_sim.fit import fit, read_recording
from powertrain_sim.fit.sensed import SKIP_S, SensedFeatures, bag_sensors
from powertrain_sim.params import load_params

ROOT = Path(__file__).resolve().parents[1] / "src/powertrain_sim/data"
FREE = ("phi_I_d", "K_II_c", "T_D2")


def case(name: str, t1: float, phases: tuple[float, float], skip: float = SKIP_S,
         starts: int = 1) -> dict[str, object]:
    bag = ROOT / "bags" / name
    truth = load_params(bag / "truth.yaml")
    config = load_params(ROOT / "config/truck_4dof.yaml")
    base = truth.replace(**{k: getattr(config, k) for k in FREE})
    sensors = bag_sensors(bag)
    assert sensors is not None
    t0 = time.perf_counter()
    feats = SensedFeatures(read_recording(bag), sensors, (0.0, t1), skip_s=skip, phases=phases)
    res = fit(base, feats, FREE, starts=starts)
    rows = {n: {"truth": getattr(truth, n), "base": getattr(base, n),
                "fitted": res.fitted.get(n), "std": res.std.get(n),
                "std_from_flywheel_sensor": res.std_from_input.get(n),
                "z": (res.fitted[n] - getattr(truth, n)) / res.std[n] if n in res.fitted else None,
                "rel_std": res.std[n] / res.fitted[n] if n in res.fitted else None}
            for n in FREE}
    return {"bag": name, "span_s": [0.0, t1], "phases": list(phases), "skip_s": skip,
            "starts": starts, "parameters": rows,
            "identifiable": res.identifiable, "not_identifiable": res.not_identifiable,
            "noise_rms": res.noise_rms, "evaluations": res.evaluations,
            "wall_s": time.perf_counter() - t0}


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("t1", nargs="*", type=float, default=[0.35])
    ap.add_argument("--phases", nargs=2, type=float, default=(0.0, 0.0), metavar=("F", "H"))
    ap.add_argument("--skip", type=float, default=SKIP_S, metavar="S",
                    help="hub windows left out after the hub's first measured sample (s)")
    ap.add_argument("--starts", type=int, default=1,
                    help="optimiser starts (at least fit's own minimum through the sensors)")
    ap.add_argument("--bags", nargs="+", default=["truth_a", "truth_b", "truth_c"])
    a = ap.parse_args()
    for t1 in a.t1:
        for b in a.bags:
            print(json.dumps(case(b, t1, (a.phases[0], a.phases[1]), a.skip, a.starts)), flush=True)
