"""Accuracy against the exact nonsmooth reference, and its cost: ``bench accuracy``.

Inputs: the bundled start-up (``synth startup``) and a rattle-heavy start-up (lower crank
speed, 1.5x the ripple: ``rattle_startup_trace``), window 0-1.5 s, instantaneous frames.
Reference: ``integrate.reference.exact_reference`` (DOP853, rtol 1e-12, metric records on
a 10 us grid; the rattle input is sensitive: rtol 1e-10 and 1e-11 differ from it by 6.5 %
and 0.13 % rms). For each method and substep: the dtheta01 trace error at the output instants
(rms of the difference / rms of the reference), the metric errors, the real-time factor
(30 s start-up, one core) and the worst and 99th-percentile time of one per-sample call.
The scipy side: ``exact_reference`` itself at the loosest rtol that meets the same goal.
"""

from __future__ import annotations

import platform
import time
import warnings
from collections.abc import Iterator
from functools import partial
from typing import Any

import numpy as np

from ..integrate import Stepper
from ..integrate.reference import exact_reference
from ..models import frame as F
from ..params import DrivelineParams
from ..signals import FlywheelTrace, startup_trace, transient_metrics
from ..signals.inputs import rattle_startup_trace
from ..signals.metrics import TransientMetrics
from .timing import best_of

WINDOW_S = 1.5
#: The issue's goal: trace rms 1 %, max/min/pp 0.5 %, t_max 1 ms, rattle 2 %.
GOAL = {"trace_rms": 0.01, "extremes": 0.005, "t_max_s": 0.001, "rattle": 0.02}
CURVE = (("exp", 2e-5), ("exp", 4e-5), ("exp", 6e-5), ("exp", 8e-5),
         ("rk4", 1e-5), ("rk4", 2e-5), ("rk4", 4e-5))
DEFAULT = ("exp", 4e-5)
SCIPY_RTOLS = (1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10, 1e-11)
REF_RTOL = 1e-12


#: seconds of input behind the real-time factors
DURATION_S = 30.0


def errors(frames: np.ndarray, m: TransientMetrics, ref_frames: np.ndarray,
           ref: TransientMetrics) -> dict[str, float]:
    """Trace rms error (fraction of the reference's rms) and metric errors."""
    w, wr = F.dtheta01(frames), F.dtheta01(ref_frames)
    out = {"trace_rms": float(np.sqrt(np.mean((w - wr) ** 2) / np.mean(wr**2)))}
    for k in ("theta01_dot_max", "theta01_dot_min", "theta01_dot_pp", "rattle_23", "rattle_34"):
        out[k] = abs(getattr(m, k) / getattr(ref, k) - 1.0)
    out["t_max_s"] = abs(m.t_max - ref.t_max)
    return out


def meets_goal(e: dict[str, float]) -> bool:
    return (e["trace_rms"] <= GOAL["trace_rms"] and e["t_max_s"] <= GOAL["t_max_s"]
            and max(e["theta01_dot_max"], e["theta01_dot_min"], e["theta01_dot_pp"])
            <= GOAL["extremes"] and max(e["rattle_23"], e["rattle_34"]) <= GOAL["rattle"])


def _step_next(steppers: Iterator[Stepper], trace: FlywheelTrace) -> Any:
    """The next fresh stepper (built outside the timing) through the whole trace."""
    return next(steppers).step(trace.t, trace.omega0)


def per_sample_times(params: DrivelineParams, trace: FlywheelTrace, method: str,
                     h: float, runs: int = 3) -> dict[str, float]:
    """Wall time of one ``Stepper.step`` call per sample (the live node's path). Each
    sample's figure is the least of ``runs`` runs (what the computation costs, without the
    machine's preemptions); the max of single runs is reported beside it."""
    s = Stepper(params, method=method, h_max=h)
    for i in range(3):  # compile (or load) every specialisation first
        s.step(trace.t[i], trace.omega0[i])
    times = np.empty((runs, trace.t.size))
    for r in range(runs):
        s = Stepper(params, method=method, h_max=h)
        for i in range(trace.t.size):
            t0 = time.perf_counter()
            s.step(trace.t[i], trace.omega0[i])
            times[r, i] = time.perf_counter() - t0
    least = times.min(axis=0)
    worst = int(np.argmax(least))
    return {"per_sample_worst_us": float(least[worst] * 1e6),
            "per_sample_worst_at_s": float(trace.t[worst]),
            "per_sample_worst_after_first_us": float(least[1:].max() * 1e6),
            "per_sample_p99_us": float(np.percentile(least, 99) * 1e6),
            "per_sample_p50_us": float(np.median(least) * 1e6),
            "per_sample_max_single_run_us": float(times.max() * 1e6)}


def run_accuracy_bench(params: DrivelineParams, rtf_duration_s: float = 30.0,
                       repeat: int = 5) -> dict[str, Any]:
    """The accuracy/cost curve and the goal's figures, measured in one process."""
    warnings.simplefilter("ignore", FutureWarning)
    inputs = {"startup": startup_trace(duration_s=WINDOW_S), "startup_rattle": rattle_startup_trace()}
    refs = {}
    for name, tr in inputs.items():
        r = exact_reference(params, tr.t, tr.omega0, rtol=REF_RTOL, n_sub=100)
        refs[name] = (r.frames, transient_metrics(r.frames, params.b, sub=r.sub), r.events)
    long = startup_trace(duration_s=rtf_duration_s)
    best_long = {pt: np.inf for pt in CURVE}  # CPU s of this thread: one core
    best_wall = {pt: np.inf for pt in CURVE}
    for pt in CURVE:
        Stepper(params, method=pt[0], h_max=pt[1]).step(long.t[:3], long.omega0[:3])
    for _ in range(repeat):  # interleaved, so that the machine's load spreads over all points
        for method, h in CURVE:
            w0, c0 = time.perf_counter(), time.thread_time()
            Stepper(params, method=method, h_max=h).step(long.t, long.omega0)
            best_long[(method, h)] = min(best_long[(method, h)], time.thread_time() - c0)
            best_wall[(method, h)] = min(best_wall[(method, h)], time.perf_counter() - w0)
    curve = []
    for method, h in CURVE:
        point: dict[str, Any] = {"method": method, "h_s": h, "default": (method, h) == DEFAULT,
                                 "real_time_factor": rtf_duration_s / best_long[(method, h)],
                                 "real_time_factor_wall": rtf_duration_s / best_wall[(method, h)]}
        ok = True
        for name, tr in inputs.items():
            fresh = iter([Stepper(params, method=method, h_max=h) for _ in range(repeat)])
            t_win, res = best_of(partial(_step_next, fresh, tr), repeat, time.thread_time)
            m = transient_metrics(res.frames, params.b, sub=res.sub)
            e = errors(res.frames, m, refs[name][0], refs[name][1])
            ok &= meets_goal(e)
            point[name] = {"errors": e, "cpu_s": t_win, "meets_goal": meets_goal(e)}
        point["meets_goal"] = ok
        curve.append(point)
    default = next(c for c in curve if c["default"])
    scipy_time, scipy_rtol, scipy_err = np.nan, None, None
    tr = inputs["startup"]  # (the rattle input needs rtol <= 1e-11, scipy slower still)
    for rtol in SCIPY_RTOLS:
        t_ref, r = best_of(partial(exact_reference, params, tr.t, tr.omega0, rtol=rtol, n_sub=25),
                           1, time.thread_time)
        e = errors(r.frames, transient_metrics(r.frames, params.b, sub=r.sub),
                   refs["startup"][0], refs["startup"][1])
        if meets_goal(e):
            scipy_time, scipy_rtol, scipy_err = t_ref, rtol, e
            break
    live = per_sample_times(params, inputs["startup_rattle"], *DEFAULT)
    return {
        "default_method": DEFAULT[0], "default_h_s": DEFAULT[1],
        "real_time_factor": default["real_time_factor"],
        "real_time_factor_wall": default["real_time_factor_wall"],
        "timing": "real_time_factor and speedup_vs_scipy: CPU time of the stepping thread "
                  "(one core; other processes' load does not count); _wall: wall-clock",
        "speedup_vs_scipy": scipy_time / default["startup"]["cpu_s"],
        "meets_goal": default["meets_goal"],
        "errors_startup": default["startup"]["errors"],
        "errors_startup_rattle": default["startup_rattle"]["errors"],
        "scipy_method": "DOP853 with event location (integrate/reference.py)",
        "scipy_rtol": scipy_rtol, "scipy_cpu_s": scipy_time, "scipy_errors": scipy_err,
        **live,
        "reference_events": {k: v[2] for k, v in refs.items()},
        "reference_metrics": {k: v[1].to_json() for k, v in refs.items()},
        "goal": GOAL, "curve": curve,
        "input": f"RTF: synthetic start-up {rtf_duration_s:g} s at 1 kHz; accuracy and "
                 f"speed-up: 0-{WINDOW_S:g} s of startup and startup_rattle",
        "machine": f"{platform.processor() or platform.machine()}, {platform.python_version()}",
    }


def plot_curve(result: dict[str, Any], path: str) -> None:
    """Accuracy/cost figure: trace rms error against real-time factor, default marked."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 5), dpi=120)
    for method, mark in (("exp", "o-"), ("rk4", "s--")):
        pts = [c for c in result["curve"] if c["method"] == method]
        for name, col in (("startup", "C0"), ("startup_rattle", "C1")):
            ax.semilogy([c["real_time_factor"] for c in pts],
                        [100 * c[name]["errors"]["trace_rms"] for c in pts], mark, color=col,
                        label=f"{method}, {name}")
            for c in pts:
                ax.annotate(f"{c['h_s'] * 1e6:g} us", (c["real_time_factor"],
                            100 * c[name]["errors"]["trace_rms"]), fontsize=7)
    d = next(c for c in result["curve"] if c["default"])
    ax.semilogy([d["real_time_factor"]], [100 * d["startup"]["errors"]["trace_rms"]], "k*",
                ms=16, label="default (exp, 40 us)")
    ax.axhline(100 * GOAL["trace_rms"], color="r", lw=0.8, label="goal: 1 % rms")
    ax.axvline(200, color="r", lw=0.8, ls=":", label="goal: 200x real time")
    ax.set_xlabel("real-time factor (30 s start-up, one core)")
    ax.set_ylabel("dtheta01 trace error, % rms of the exact reference")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path)
