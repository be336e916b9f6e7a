"""The fit goal's figures (docs/performance.md): three truth cases, recovered vs truth vs sigma.

Each case (``fit.check.fit_case``) hides ``FREE`` 20 % off the bundled config's values (signs
from the seed) on the first ``SPAN_S`` of the synthetic start-up, measures the hub speed
with 0.7 rad/s rms white noise, and fits ``FREE`` from the config's values. Prints JSON.
Run: ``nice -n 15 python tools/measure_fit.py``.
"""

from __future__ import annotations

import json
import time

from powertrain_sim.fit import HubFeatures, fit
from powertrain_sim.fit.check import fit_case
from powertrain_sim.params import load_params

FREE = ("phi_I_d", "K_II_c", "T_D2")
SPAN_S = 0.35
SEEDS = (1, 2, 3, 4, 5)


def main() -> None:
    base = load_params()
    out = []
    for seed in SEEDS:
        case = fit_case(base, FREE, seed, SPAN_S)
        t0 = time.perf_counter()
        res = fit(base, HubFeatures(case.recording), FREE)
        wall = time.perf_counter() - t0
        rows = {n: {"truth": getattr(case.truth, n), "base": getattr(base, n),
                    "fitted": res.fitted.get(n), "std": res.std.get(n),
                    "z": (res.fitted[n] - getattr(case.truth, n)) / res.std[n]
                    if n in res.fitted else None,
                    "rel_std": res.std[n] / res.fitted[n] if n in res.fitted else None}
                for n in FREE}
        out.append({"seed": seed, "parameters": rows, "identifiable": res.identifiable,
                    "not_identifiable": res.not_identifiable, "noise_rms": res.noise_rms,
                    "evaluations": res.evaluations, "wall_s": wall})
    print(json.dumps({"free": FREE, "span_s": SPAN_S, "cases": out}, indent=2))


if __name__ == "__main__":
    main()
