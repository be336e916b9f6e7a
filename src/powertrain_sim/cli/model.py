"""params, eig, simulate: the parameter set and the model on one input."""

from __future__ import annotations

import argparse
import time
from typing import Any

from ..params import UNITS, load_params
from ._common import (
    UsageError,
    config_arg,
    emit,
    given,
    input_args,
    json_arg,
    metrics_window_arg,
    param_default,
    positive,
    trace_window,
)


def cmd_params(args: argparse.Namespace) -> None:
    params = load_params(args.config)
    if args.json:
        emit(params.to_dict())
        return
    for k, v in params.to_dict().items():
        print(f"{k:14s} {v:<14.6g} {UNITS[k]}" if isinstance(v, float) else f"{k:14s} {v!s:<14} {UNITS[k]}")


def cmd_eig(args: argparse.Namespace) -> None:
    from ..models.fourdof import STAGES, modes

    params = load_params(args.config)
    result = {f"stage_{s}": modes(params, s) for s in STAGES}
    if args.json:
        out: dict[str, Any] = {k: list(m.frequencies_hz) for k, m in result.items()}
        out["eigenvectors"] = {k: [list(v) for v in m.shapes] for k, m in result.items()}
        emit(out)
        return
    for key, m in result.items():
        print(f"{key} (flywheel fixed, b = 0)")
        for f, v in zip(m.frequencies_hz, m.shapes, strict=True):
            print(f"  {f:9.2f} Hz   " + " ".join(f"{a:5.2f}" for a in v))


def cmd_simulate(args: argparse.Namespace) -> None:
    from ..estimator import Estimator
    from ..paper import TABLE2
    from ..signals import transient_metrics

    params = load_params(args.config)
    trace, window = trace_window(args)
    Estimator(params, model=args.model).push(trace.t[:3], trace.omega0[:3])  # load the kernel
    est = Estimator(params, model=args.model, metrics_window_s=args.metrics_window,
                    **given(args, h_max="h_max"))
    t0 = time.perf_counter()
    block = est.push(trace.t, trace.omega0)
    wall = time.perf_counter() - t0
    try:
        metrics = transient_metrics(block.frames, params.b, window, sub=block.sub)
    except ValueError as exc:  # an empty window, or an input whose time runs backwards
        source = "--window" if args.window else "the metrics window (from --input)"
        raise UsageError(f"{source} {window[0]:g} {window[1]:g}: {exc}") from None
    out = {**metrics.to_json(), "wall_s": wall, "model": args.model, "input": trace.name,
           "window_s": list(window), "input_counts": est.counts.as_dict(),
           "metrics_window_s": args.metrics_window,
           "metrics_last_window": est.windowed_metrics().to_json() if block.frames.size else {}}
    if args.json:
        emit(out)
        return
    print(f"{trace.name}, {args.model}, window {window[0]:g}-{window[1]:g} s, "
          f"{metrics.n} samples, {wall * 1e3:.1f} ms wall")
    print(f"{'quantity':24s} {'this model':>11s} {'paper exp.':>11s} {'paper model':>11s}")
    for k in ("theta01_dot_max_rpm", "theta01_dot_min_rpm", "theta01_dot_pp_rpm", "t_max_s"):
        e, m = TABLE2["experiment"][k], TABLE2["paper_model"][k]
        print(f"{k:24s} {out[k]:11.3f} {e:11.3f} {m:11.3f}")
    for k in ("rattle_23_pct", "rattle_34_pct"):
        print(f"{k:24s} {out[k]:11.3f} {'-':>11s} {'-':>11s}")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("params", help="print the resolved parameter set (SI units)")
    config_arg(p)
    json_arg(p)
    p.set_defaults(func=cmd_params)

    p = sub.add_parser("eig", help="natural frequencies and mode shapes of the linearised model")
    config_arg(p)
    json_arg(p)
    p.set_defaults(func=cmd_eig)

    p = sub.add_parser("simulate", help="run the model over a flywheel input, print the metrics")
    config_arg(p)
    p.add_argument("--model", choices=("4dof", "2dof"), default="4dof")
    input_args(p)
    p.add_argument("--h-max", type=positive,
                   default=param_default("estimator", "Estimator", "h_max"),
                   help="largest substep (s, default %(default)s)")
    metrics_window_arg(p)
    json_arg(p)
    p.set_defaults(func=cmd_simulate)
