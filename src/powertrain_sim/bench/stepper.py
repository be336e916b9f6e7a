"""Benchmark of the stepper: real-time factor and speed-up over solve_ivp at equal accuracy.

Accuracy bar (issue 2): dtheta01 max, min and peak-to-peak within 1 %, t_max within 2 ms,
rattle metrics within 5 % of a tight reference (LSODA, rtol 1e-10). The scipy timing uses
the loosest rtol that still meets the same bar, so both sides deliver the same accuracy.
"""

from __future__ import annotations

from functools import partial
from typing import Any

import numpy as np

from ..integrate import Stepper, reference_solution
from ..paper import STARTUP_WINDOW
from ..params import DrivelineParams
from ..signals import TransientMetrics, startup_trace, transient_metrics
from . import machine
from .timing import best_of

REPEATS = 5  # timed runs of the long stepper run (the best kept)
RTOLS = (1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9)
TIGHT_RTOL = 1e-10
DURATION_S = 30.0


def accuracy_errors(m: TransientMetrics, ref: TransientMetrics) -> dict[str, float]:
    """Relative errors (absolute in s for t_max) of the metrics the bar checks."""
    rel = {k: abs(getattr(m, k) / getattr(ref, k) - 1.0)
           for k in ("theta01_dot_max", "theta01_dot_min", "theta01_dot_pp",
                     "rattle_23", "rattle_34")}
    return {**rel, "t_max_s": abs(m.t_max - ref.t_max)}


def meets_bar(err: dict[str, float]) -> bool:
    return (max(err[k] for k in ("theta01_dot_max", "theta01_dot_min", "theta01_dot_pp")) <= 0.01
            and err["t_max_s"] <= 0.002 and max(err["rattle_23"], err["rattle_34"]) <= 0.05)


def run_bench(params: DrivelineParams, duration_s: float = DURATION_S,
              repeat: int = REPEATS) -> dict[str, Any]:
    """Measure everything in one process; returns the JSON-ready figures.

    Timings are the best of several runs (the least disturbed by other load on the
    machine): ``repeat`` for the long run, 4 x ``repeat`` for the short stepper run and
    3 (at most ``repeat``) for each scipy tolerance.
    """
    if repeat < 1:
        raise ValueError(f"repeat must be >= 1, got {repeat}")
    long = startup_trace(duration_s=duration_s)
    Stepper(params).step(long.t[:3], long.omega0[:3])  # compile (or load the cache) first
    t_long, _ = best_of(lambda: Stepper(params).step(long.t, long.omega0), repeat)

    win = startup_trace(duration_s=STARTUP_WINDOW[1])
    fresh = iter([Stepper(params) for _ in range(4 * repeat)])  # built outside the timing
    t_step, res = best_of(lambda: next(fresh).step(win.t, win.omega0), 4 * repeat)
    tight = reference_solution(params, win.t, win.omega0, rtol=TIGHT_RTOL)
    ref = transient_metrics(tight, params.b)
    step_err = accuracy_errors(transient_metrics(res.frames, params.b), ref)

    scipy_time, scipy_rtol, scipy_err = np.nan, None, None
    for rtol in RTOLS:
        t_ref, frames = best_of(partial(reference_solution, params, win.t, win.omega0, rtol=rtol),
                                min(3, repeat))
        err = accuracy_errors(transient_metrics(frames, params.b), ref)
        if meets_bar(err):
            scipy_time, scipy_rtol, scipy_err = t_ref, rtol, err
            break
    return {
        "real_time_factor": duration_s / t_long,
        "speedup_vs_scipy": scipy_time / t_step,
        "stepper_wall_s_per_sim_s": t_long / duration_s,
        "stepper_h_max_s": Stepper(params).h_max,
        "stepper_meets_bar": meets_bar(step_err),
        "stepper_errors": step_err,
        "scipy_method": "DOP853 with event location (integrate/reference.py)",
        "scipy_rtol": scipy_rtol,
        "scipy_wall_s": scipy_time,
        "scipy_errors": scipy_err,
        "stepper_wall_s": t_step,
        "input": f"synthetic start-up, {duration_s:g} s at 1 kHz (RTF); 0-1.5 s (speed-up)",
        "machine": machine(),
    }
