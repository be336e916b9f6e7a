"""Speed of the SDOF sweep's compiled integrator: ns per RK4 step, best of 3 x 7 runs of
400 000 steps (case 1 of Table 3: eta 0.1, Tp 0.05, Th 0.1, zeta 0.015), and one whole
``run_sweep`` (alpha 0.01). Run: .venv/bin/python tools/measure_sweep_rk4.py"""

from __future__ import annotations

import time

import numpy as np

from powertrain_sim.models.sdof import SdofParams
from powertrain_sim.study.sdof import sweep as S


def main() -> None:
    p = SdofParams(eta=0.1, Tp=0.05, Th=0.1, zeta=0.015)
    pv, n, h = p.vector(), 400_000, 0.01
    S._segment(np.array([p.theta_m, 0.0]), pv, h, 4, 0.0, 0.3, 0.001, 100.0)  # compile or load
    best = []
    for _ in range(3):
        runs = []
        for _ in range(7):
            x = np.array([p.theta_m, 0.0])
            t0 = time.perf_counter()
            S._segment(x, pv, h, 4, 0.0, 0.25, 0.001, n * h)
            runs.append(time.perf_counter() - t0)
        best.append(min(runs) / n * 1e9)
    print(f"RK4 step: {min(best):.1f} ns (best of each round: {', '.join(f'{b:.1f}' for b in best)})")
    t0 = time.perf_counter()
    r = S.run_sweep(p, 0.01)
    print(f"run_sweep (case 1, alpha 0.01): {(time.perf_counter() - t0) * 1e3:.1f} ms, Emax {r.Emax!r}")


if __name__ == "__main__":
    main()
