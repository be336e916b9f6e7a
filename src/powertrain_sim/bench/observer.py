"""Benchmark of the observer: accuracy against open loop on in-memory truth cases, and cost.

Each case (``observe/truth.py``) hides a parameter set 20 % off the config's and measures
its hub speed at 1 kHz with white noise. Open loop (the ``Estimator``, nominal parameters)
and the ``Observer`` (nominal parameters + the measured hub speed) run on the same
flywheel input; errors are against the truth's frames. Cost: the observer fed one sample
per call, as the node does, wall-clock per call (p50, p99, worst) and the real-time factor
of that loop; then the accuracy and cost (batch, best of ``REPEAT`` per case) of ensemble
sizes 12, 24, 48, of a 250 Hz update and of members whose switches are located.
"""

from __future__ import annotations

import time
from dataclasses import replace
from typing import Any

import numpy as np

from ..estimator import Estimator
from ..models import frame as F
from ..observe import Observer, ObserverConfig
from ..observe.truth import HUB_NOISE, TruthCase, truth_case
from ..params import DrivelineParams
from . import machine
from .timing import best_of

DURATION_S = 2.0  # of each truth case (the start-up's transient and the run to the flare)
SEEDS = (0, 1, 2, 3)
REPEAT = 3  # batch timings of the variants: the best of this many runs per case
#: (name, members, update every n-th sample, the members' switches)
VARIANTS: tuple[tuple[str, int, int, str], ...] = (
    ("members_12", 12, 1, "substep_end"), ("members_24", 24, 1, "substep_end"),
    ("members_48", 48, 1, "substep_end"), ("update_250hz", 24, 4, "substep_end"),
    ("members_24_located", 24, 1, "located"))


def _rms(e: np.ndarray) -> float:
    return float(np.sqrt(np.mean(e * e)))


def case_errors(case: TruthCase, frames: np.ndarray, std: np.ndarray | None) -> dict[str, float]:
    """rms errors of dtheta01 (rad/s) and theta01 (rad) against the truth; with ``std``,
    the fraction of samples whose theta01 lies within the 2-sigma band."""
    truth = case.frames
    out = {"dtheta01_rms": _rms(F.dtheta01(frames) - F.dtheta01(truth)),
           "theta01_rms": _rms(frames[:, F.THETA01] - truth[:, F.THETA01])}
    if std is not None:
        inside = np.abs(frames[:, F.THETA01] - truth[:, F.THETA01]) <= 2.0 * std[:, F.THETA01]
        out["theta01_in_2sigma"] = float(np.mean(inside))
    return out


def _observe(params: DrivelineParams, case: TruthCase, cfg: ObserverConfig,
             every: int = 1, repeat: int = 1) -> tuple[dict[str, float], float, int]:
    hub = case.hub.copy()
    if every > 1:
        hub[np.arange(hub.size) % every != 0] = np.nan
    def run() -> tuple[Any, Observer]:
        ob = Observer(params, cfg)
        return ob.push(case.trace.t, case.trace.omega0, hub), ob

    # the same result each time (seeded): the least disturbed time
    wall, (block, ob) = best_of(run, max(1, repeat))
    return case_errors(case, block.frames, block.std), wall, ob.member_resets


def _per_sample(params: DrivelineParams, case: TruthCase, cfg: ObserverConfig) -> np.ndarray:
    """Wall-clock (us) of each one-sample push, the live path."""
    ob = Observer(params, cfg)
    t, w, y = case.trace.t, case.trace.omega0, case.hub
    cost = np.empty(t.size)
    for k in range(t.size):
        a = time.perf_counter_ns()
        ob.push(t[k:k + 1], w[k:k + 1], y[k:k + 1])
        cost[k] = (time.perf_counter_ns() - a) * 1e-3
    return cost


def run_observer_bench(params: DrivelineParams, duration_s: float = DURATION_S,
                       seeds: tuple[int, ...] = SEEDS) -> dict[str, Any]:
    """Open loop vs observer over the truth cases of ``seeds``; JSON-ready figures."""
    cfg = ObserverConfig()
    cases = [truth_case(params, s, duration_s) for s in seeds]
    _per_sample(params, truth_case(params, 0, 0.01), cfg)  # load the compiled code first
    rows: list[dict[str, Any]] = []
    for case in cases:
        ol = Estimator(params).push(case.trace.t, case.trace.omega0).frames
        e_ol = case_errors(case, ol, None)
        e_ob, _, resets = _observe(params, case, replace(cfg, seed=case.seed))
        rows.append({"seed": case.seed, "open_loop": e_ol, "observer": e_ob, "member_resets": resets,
                     "dtheta01_ratio": e_ob["dtheta01_rms"] / e_ol["dtheta01_rms"],
                     "theta01_ratio": e_ob["theta01_rms"] / e_ol["theta01_rms"]})
    cost = np.concatenate([_per_sample(params, c, replace(cfg, seed=c.seed)) for c in cases])
    variants = {}
    for name, members, every, events in VARIANTS:
        v = replace(cfg, members=members, member_events=events)
        res = [_observe(params, c, replace(v, seed=c.seed), every, REPEAT) for c in cases]
        ratios = [r[0]["dtheta01_rms"] / row["open_loop"]["dtheta01_rms"]
                  for r, row in zip(res, rows, strict=True)]
        wall = sum(r[1] for r in res)
        variants[name] = {
            "members": members, "update_rate_hz": 1000.0 / every, "member_events": events,
            "dtheta01_ratio_max": max(ratios),
            "theta01_in_2sigma_min": min(r[0]["theta01_in_2sigma"] for r in res),
            "member_resets": sum(r[2] for r in res),
            "us_per_sample_batch": wall / sum(c.trace.t.size for c in cases) * 1e6}
    ratio: list[float] = [r["dtheta01_ratio"] for r in rows]
    cover: list[float] = [r["observer"]["theta01_in_2sigma"] for r in rows]
    return {
        "cases": len(cases), "case_duration_s": duration_s, "hub_noise_rad_s": HUB_NOISE,
        "members": cfg.members, "update_rate_hz": 1000.0, "member_events": cfg.member_events,
        "dtheta01_ratio_max": max(ratio), "dtheta01_ratio_mean": float(np.mean(ratio)),
        "goal_ratio_le_1_3": max(ratio) <= 1.0 / 3.0,
        "theta01_in_2sigma_min": min(cover), "goal_coverage_ge_0_9": min(cover) >= 0.9,
        "per_sample_us_p50": float(np.percentile(cost, 50)),
        "per_sample_us_p99": float(np.percentile(cost, 99)),
        "per_sample_us_worst": float(cost.max()),
        "real_time_factor": float(cost.size * 1e3 / cost.sum()),  # 1 ms of input per sample
        "per_case": rows, "variants": variants, "machine": machine(),
    }
