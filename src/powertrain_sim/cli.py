"""Command line: argument parsing only; every command is a few lines over the layers below."""

from __future__ import annotations

import argparse
import json
import signal
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from . import __version__
from .bag.writer import BagError
from .params import DEFAULT_CONFIG, FIELDS, UNITS, ParamError, load_params

PROG = "powertrain-sim"


class UsageError(Exception):
    """Bad input from the user: printed as one line, exit status 2."""


def _emit(obj: Any) -> None:
    print(json.dumps(obj, indent=2, allow_nan=False))


def _config_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument("--config", type=Path, default=DEFAULT_CONFIG,
                   help="vehicle parameter YAML (default: config/truck_4dof.yaml)")


# --- commands -----------------------------------------------------------------------------

def cmd_params(args: argparse.Namespace) -> None:
    params = load_params(args.config)
    if args.json:
        _emit(params.to_dict())
        return
    for k, v in params.to_dict().items():
        print(f"{k:14s} {v:<14.6g} {UNITS[k]}" if isinstance(v, float) else f"{k:14s} {v:<14} {UNITS[k]}")


def cmd_eig(args: argparse.Namespace) -> None:
    from .models.fourdof import STAGES, modes

    params = load_params(args.config)
    result = {f"stage_{s}": modes(params, s) for s in STAGES}
    if args.json:
        out: dict[str, Any] = {k: list(m.frequencies_hz) for k, m in result.items()}
        out["eigenvectors"] = {k: [list(v) for v in m.shapes] for k, m in result.items()}
        _emit(out)
        return
    for key, m in result.items():
        print(f"{key} (flywheel fixed, b = 0)")
        for f, v in zip(m.frequencies_hz, m.shapes, strict=True):
            print(f"  {f:9.2f} Hz   " + " ".join(f"{a:5.2f}" for a in v))


def cmd_simulate(args: argparse.Namespace) -> None:
    from .estimator import Estimator
    from .paper import TABLE2
    from .signals import transient_metrics

    params = load_params(args.config)
    trace, window = _trace_window(args)
    Estimator(params, model=args.model).push(trace.t[:3], trace.omega0[:3])  # load the kernel
    est = Estimator(params, model=args.model, h_max=args.h_max)
    t0 = time.perf_counter()
    block = est.push(trace.t, trace.omega0)
    wall = time.perf_counter() - t0
    try:
        metrics = transient_metrics(block.frames, params.b, window, sub=block.sub)
    except ValueError as exc:
        raise UsageError(f"--window {window[0]:g} {window[1]:g}: {exc}") from None
    out = {**metrics.to_json(), "wall_s": wall, "model": args.model, "input": trace.name,
           "window_s": list(window), "input_counts": est.counts.as_dict()}
    if args.json:
        _emit(out)
        return
    print(f"{trace.name}, {args.model}, window {window[0]:g}-{window[1]:g} s, "
          f"{metrics.n} samples, {wall * 1e3:.1f} ms wall")
    print(f"{'quantity':24s} {'this model':>11s} {'paper exp.':>11s} {'paper model':>11s}")
    for k in ("theta01_dot_max_rpm", "theta01_dot_min_rpm", "theta01_dot_pp_rpm", "t_max_s"):
        e, m = TABLE2["experiment"][k], TABLE2["paper_model"][k]
        print(f"{k:24s} {out[k]:11.3f} {e:11.3f} {m:11.3f}")
    for k in ("rattle_23_pct", "rattle_34_pct"):
        print(f"{k:24s} {out[k]:11.3f} {'-':>11s} {'-':>11s}")


def _trace_window(args: argparse.Namespace) -> tuple[Any, tuple[float, float]]:
    """The input of --input and the metrics window (--window, else 0-1.5 s for the start-up,
    else the whole input)."""
    from .paper import STARTUP_WINDOW
    from .signals import load_trace, shutdown_trace, startup_trace

    if args.input == "startup":
        trace = startup_trace(rate_hz=args.rate_hz)
    elif args.input == "shutdown":
        trace = shutdown_trace(rate_hz=args.rate_hz)
    else:
        trace = load_trace(args.input)
    if args.window is not None:
        window = _window_pair(args.window)
    elif args.input == "startup":
        window = STARTUP_WINDOW
    else:
        window = (float(trace.t[0]), float(trace.t[-1]))
    return trace, window


def _window_pair(w: Sequence[float]) -> tuple[float, float]:
    if not w[0] < w[1]:
        raise UsageError(f"--window {w[0]:g} {w[1]:g}: T0 must be below T1")
    return float(w[0]), float(w[1])


def _progress(args: argparse.Namespace) -> Any:
    from .offline import progress_bar

    return progress_bar if sys.stderr.isatty() and not args.json else None


def cmd_analyze(args: argparse.Namespace) -> None:
    from .report.analyze import analyze
    from .report.write import write_analysis
    from .signals.spectra import StftSettings

    stft = StftSettings(args.stft_window, args.stft_overlap, args.stft_zero_pad)
    window = _window_pair(args.window) if args.window else None
    try:
        a = analyze(args.bag, load_params(args.config), window, stft)
    except ValueError as exc:  # an empty or too short window
        if window is None or isinstance(exc, ParamError):
            raise
        raise UsageError(f"--window {window[0]:g} {window[1]:g}: {exc}") from None
    files = write_analysis(a, args.out)
    out = {**a.to_json(), "files": [str(f) for f in files]}
    if args.json:
        _emit(out)
        return
    m = out["metrics"]
    print(f"{args.bag}: window {a.window[0]:.3f}-{a.window[1]:.3f} s ({a.window_source})"
          + (", run through the model first" if a.estimated else ""))
    for k in ("theta01_dot_max_rpm", "theta01_dot_min_rpm", "theta01_dot_pp_rpm", "t_max_s",
              "rattle_23_pct", "rattle_34_pct", "loss_fraction_23", "loss_fraction_34"):
        print(f"  {k:22s} {m[k]:.6g}")
    print(f"  {'stage_transitions':22s} {out['stage_transitions']['total']}")
    print(f"written: {args.out / 'report.html'} and {len(files) - 1} more files")


def cmd_sweep(args: argparse.Namespace) -> None:
    import numpy as np

    from .report.write import write_sweep
    from .study.sweep4dof import sweep

    if args.param not in FIELDS:
        raise UsageError(f"--param: unknown parameter '{args.param}'")
    if args.steps < 2:
        raise UsageError(f"--steps {args.steps}: need at least 2")
    params = load_params(args.config)
    trace, window = _trace_window(args)
    factors = [float(f) for f in np.linspace(args.factor[0], args.factor[1], args.steps)]
    progress = _progress(args)
    try:  # every case's set is validated before any runs
        res = sweep(params, args.param, factors, trace, window, model=args.model, progress=progress)
    except ParamError as exc:
        raise UsageError(f"--factor {args.factor[0]:g} {args.factor[1]:g}: {exc}") from None
    if progress is not None:
        sys.stderr.write("\n")
    files = write_sweep(res, args.out)
    out = {**res.to_json(), "files": [str(f) for f in files]}
    if args.json:
        _emit(out)
        return
    print(f"{'factor':>8s} {'pp (rpm)':>10s} {'rattle_23 (%)':>14s} {'rattle_34 (%)':>14s}")
    for c in out["cases"]:
        print(f"{c['factor']:8.3f} {c['theta01_dot_pp_rpm']:10.1f} {c['rattle_23_pct']:14.2f} "
              f"{c['rattle_34_pct']:14.2f}")
    print(f"correlation(pp, rattle_23) = {out['correlation_pp_rattle_23']}")
    print(f"written: {args.out / 'report.html'}, sweep.png, sweep.json")


def cmd_compare(args: argparse.Namespace) -> None:
    from .report.write import write_compare
    from .study.sweep4dof import compare

    params = load_params(args.config)
    trace, window = _trace_window(args)
    progress = _progress(args)
    res = compare(params, trace, window, progress=progress)
    if progress is not None:
        sys.stderr.write("\n")
    files = write_compare(res, params, trace, args.out)
    out = {**res.to_json(), "files": [str(f) for f in files]}
    if args.json:
        _emit(out)
        return
    print(f"{'quantity':22s} {'4dof':>10s} {'2dof':>10s} {'2dof-4dof':>10s}")
    for k, d in out["difference_2dof_minus_4dof"].items():
        print(f"{k:22s} {out['4dof'][k]:10.4g} {out['2dof'][k]:10.4g} {d:10.4g}")
    print(f"dtheta01: correlation {out['dtheta01_correlation']:.3f}, "
          f"RMS difference {out['dtheta01_rms_difference_rpm']:.1f} rpm")
    print(f"written: {args.out / 'report.html'} and {len(files) - 1} more files")


def cmd_bench(args: argparse.Namespace) -> None:
    from .bench import run_analyze_bench, run_bench, run_estimate_bench

    if args.node:
        from .ros.bench_node import run_node_bench

        result = run_node_bench(seconds=args.duration or 4.0, batch_period_s=args.batch_period,
                                record=args.record, baseline=args.baseline)
        if args.json:
            _emit(result)
        else:
            for k, v in result.items():
                print(f"{k:34s} {v}")
        return
    params = load_params(args.config)
    if args.accuracy:
        from .bench_accuracy import plot_curve, run_accuracy_bench

        result = run_accuracy_bench(params, rtf_duration_s=args.duration or 30.0)
        if args.plot:
            plot_curve(result, str(args.plot))
    elif args.analyze:
        result = run_analyze_bench(params, duration_s=args.duration or 60.0)
    elif args.estimate:
        result = run_estimate_bench(params, duration_s=args.duration or 60.0)
    else:
        result = run_bench(params, duration_s=args.duration or 30.0)
    if args.json:
        _emit(result)
        return
    for k, v in result.items():
        print(f"{k:26s} {v}")


def cmd_identify(args: argparse.Namespace) -> None:
    from .study.identify import identify, load_targets, write_identified

    base = load_params(args.config)
    targets = load_targets(args.targets)
    if args.free:
        bad = [k for k in args.free if k not in FIELDS]
        if bad:
            raise UsageError(f"--free: unknown parameter '{bad[0]}'")
        targets = targets.with_free(tuple(args.free))
    result = identify(base, targets, starts=args.starts, seed=args.seed)
    if args.out is not None:
        write_identified(args.config, result, args.out)
    if args.json:
        _emit({**result.to_json(), "written": str(args.out) if args.out else None})
        return
    print(f"max frequency error {result.max_frequency_error * 100:.3f} %, "
          f"max eigenvector magnitude error {result.max_shape_error:.3f}")
    for k in result.free:
        print(f"  {k:8s} {getattr(result.params, k):<12.6g} {UNITS[k]}")
    if args.out is not None:
        print(f"written: {args.out}")


def cmd_synth(args: argparse.Namespace) -> None:
    from .offline import synth_bag
    from .signals import shutdown_trace, startup_trace

    make = startup_trace if args.kind == "startup" else shutdown_trace
    kwargs = {"rate_hz": args.rate_hz}
    if args.duration is not None:
        kwargs["duration_s"] = args.duration
    n = synth_bag(make(**kwargs), args.out)
    print(f"{args.out}: {n} messages on /flywheel/joint_states")


def cmd_bag_info(args: argparse.Namespace) -> None:
    from .bag import bag_summary

    info = bag_summary(args.bag)
    if args.json:
        _emit(info)
        return
    start, end = info["start_ns"], info["end_ns"]
    print(f"Files:             {', '.join(info['files'])}")
    print(f"Bag size:          {info['bag_size_bytes'] / 2**20:.1f} MiB")
    print(f"Storage id:        {info['storage_id']}")
    print(f"ROS Distro:        {info['ros_distro']}")
    print(f"Duration:          {info['duration_s']:.9f}s")
    print(f"Start:             {_stamp(start)} ({start / 1e9:.9f})")
    print(f"End:               {_stamp(end)} ({end / 1e9:.9f})")
    print(f"Messages:          {info['messages']}")
    for i, t in enumerate(info["topics"]):
        head = "Topic information: " if i == 0 else " " * 19
        print(f"{head}Topic: {t['topic']} | Type: {t['type']} | Count: {t['count']} | "
              f"Serialization Format: {t['serialization_format']}")


def _stamp(ns: int) -> str:
    import datetime as dt

    when = dt.datetime.fromtimestamp(ns // 1_000_000_000, tz=dt.UTC)
    return f"{when:%b %e %Y %H:%M:%S}.{ns % 1_000_000_000:09d}"


def cmd_bag_recover(args: argparse.Namespace) -> None:
    from .bag import recover

    rep = recover(args.bag)
    state = "was complete; rewritten" if rep.complete else "recovered from a truncated file"
    print(f"{rep.bag}: {state}, {rep.messages} messages")
    for topic, n in sorted(rep.topics.items()):
        print(f"  {topic}: {n}")


def cmd_estimate(args: argparse.Namespace) -> None:
    from .offline import estimate_bag, progress_bar

    params = load_params(args.config)
    progress = progress_bar if sys.stderr.isatty() and not args.json else None
    res = estimate_bag(args.bag, args.out, params, input_topic=args.input_topic,
                       joint=args.joint, output_rate_hz=args.output_rate_hz,
                       average=args.output_filter == "mean", compression=args.compression,
                       progress=progress)
    if progress is not None:
        sys.stderr.write("\n")
    s = res.summary
    if args.json:
        _emit({**s, "error": res.error})
    else:
        print(f"{s['output_bag']}: {s['messages_written']} messages, {s['duration_s']:.3f} s "
              f"of input in {s['wall_s']:.2f} s ({s['real_time_factor']:.0f}x real time)")
        print(f"input: {s['input_counts']}")
        for k, v in s["metrics"].items():
            print(f"  {k:22s} {v:.6g}")
    if res.error:
        raise UsageError(res.error)


def cmd_replay(args: argparse.Namespace) -> None:
    import rclpy

    from .ros.replay import ReplayOptions, parse_remap, replay

    opts = ReplayOptions(rate=args.rate, clock=args.clock, loop=args.loop,
                         start_offset_s=args.start_offset, topics=tuple(args.topics or ()),
                         remap=parse_remap(args.remap or ()),
                         wait_for_subscribers_s=args.wait_for_subscribers)
    rclpy.init(args=args.ros_args)
    node = rclpy.create_node("powertrain_replay")
    try:
        n = replay(node, args.bag, opts)
        print(f"{args.bag}: {n} messages published")
    finally:
        node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()


def cmd_node(args: argparse.Namespace) -> None:
    from .ros.node import main as node_main

    code = node_main(["powertrain-sim", *args.ros_args])
    if code:
        raise SystemExit(code)


def cmd_demo(args: argparse.Namespace) -> None:
    from .ros.demo import run_demo

    run_demo(out_dir=args.out, rate=args.rate, bag=args.bag)


_SDOF_FLAGS = ("eta", "tp", "th", "gamma_a", "zeta", "alpha")


def _sdof_runs(args: argparse.Namespace) -> list[tuple[Any, float]]:
    """(SdofParams, signed alpha) of every run the sdof flags ask for."""
    from .models.sdof import SdofParams
    from .study.cases import case

    given = [f"--{k.replace('_', '-')}" for k in _SDOF_FLAGS if getattr(args, k) is not None]
    if args.case is not None:
        if given:
            raise UsageError(f"--case {args.case} takes Table 3's values; drop {given[0]}")
        return [(c.params, c.alpha) for c in case(args.case, args.direction)]
    try:
        p = SdofParams(eta=1.0 if args.eta is None else args.eta, Tp=args.tp or 0.0,
                       Th=args.th or 0.0, gamma_a=0.2 if args.gamma_a is None else args.gamma_a,
                       zeta=0.015 if args.zeta is None else args.zeta)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    alpha = 0.001 if args.alpha is None else args.alpha
    signs = {None: (1.0,), "up": (1.0,), "down": (-1.0,), "both": (1.0, -1.0)}[args.direction]
    return [(p, s * alpha) for s in signs]


def cmd_sdof(args: argparse.Namespace) -> None:
    from .study.formulas import formulas_json
    from .study.sweep import run_sweep

    if args.from_config is not None:
        return _sdof_bridge(args)
    if args.order is not None or args.rpm_per_s is not None or args.ripple_rpm is not None:
        raise UsageError("--order, --rpm-per-s and --ripple-rpm need --from-config")
    out = []
    for i, (p, alpha) in enumerate(_sdof_runs(args)):
        r = run_sweep(p, alpha, args.omega_start, args.omega_end)
        out.append({**r.to_json(), "formula": formulas_json(p, alpha)})
        if args.plot is not None:
            from .study.sweep_plots import plot_envelopes, plot_spectrograms

            name = f"sdof_{i:02d}_{r.direction}"
            plot_spectrograms([(name, r)], args.plot / f"{name}_spectrogram.png", cols=1)
            plot_envelopes([(name, [(name, r)])], args.plot / f"{name}_envelope.png")
    if args.json:
        _emit(out[0] if len(out) == 1 else out)
        return
    for o in out:
        f = o["formula"]
        print(f"eta {o['eta']:g} Tp {o['Tp']:g} Th {o['Th']:g} zeta {o['zeta']:g} "
              f"alpha {o['alpha']:+g}: Emax {o['Emax']:.4f} (Eq. 46: {f['Emax']:.4f}), "
              f"Omega_p {o['Omega_p']:.4f} (Eq. {47 if o['alpha'] > 0 else 48}: {f['Omega_p']:.4f})")


def _sdof_bridge(args: argparse.Namespace) -> None:
    from .study.bridge import bridge

    extra = ("case", *_SDOF_FLAGS, "direction", "omega_start", "omega_end", "plot")
    if any(getattr(args, k) is not None for k in extra):
        raise UsageError("--from-config maps the vehicle and its ramp to the SDOF: drop --case, "
                         "the SDOF parameters, --direction, --omega-start/end and --plot")
    if args.rpm_per_s is None:
        raise UsageError("--from-config needs --rpm-per-s (> 0 run-up, < 0 run-down)")
    res = bridge(load_params(args.from_config), args.order or 2, args.rpm_per_s,
                 args.ripple_rpm or 40.0)
    out = res.to_json()
    if args.json:
        _emit(out)
        return
    s = out["sdof"]
    print(f"SDOF: eta {s['eta']:.4g} Tp {s['Tp']:.4g} Th {s['Th']:.4g} gamma_a {s['gamma_a']:.4g} "
          f"zeta {s['zeta']:.4g} alpha {s['alpha']:+.4g} (vehicle theta_m {s['theta_m_vehicle']:.3f})")
    for key in ("formula", "sdof_sweep", "twodof"):
        o = out[key]
        print(f"{key:11s} Emax {o['Emax_rad']:.4f} rad, amplitude {o['amplitude_rad']:.4f} rad, "
              f"at {o['peak_rpm']:.0f} rpm")


def cmd_paper(args: argparse.Namespace) -> None:
    from .offline import progress_bar
    from .study.reproduce import reproduce

    progress = progress_bar if sys.stderr.isatty() and not args.json else None
    summary = reproduce(args.out, progress)
    if progress is not None:
        sys.stderr.write("\n")
    if args.json:
        _emit(summary)
        return
    print((args.out / "claims.md").read_text(encoding="utf-8"), end="")
    print(f"{summary['runs']} sweeps; written to {args.out}: {', '.join(summary['files'])}")


def cmd_hbm(args: argparse.Namespace) -> None:
    import numpy as np

    from .study.cases import case
    from .study.hbm import HbmOptions, harmonic_balance

    if args.fig12 is not None:
        return _hbm_fig12(args)
    if args.steps is not None and args.omega is not None:
        raise UsageError("--steps goes with --omega-range A B, not with --omega")
    if args.omega is not None:
        omegas = [args.omega]
    else:
        lo, hi = args.omega_range or (0.25, 1.8)
        if args.steps is not None and args.steps < 2:
            raise UsageError(f"--steps {args.steps}: must be >= 2")
        omegas = np.linspace(lo, hi, args.steps or 32)
    n_max = args.n_max
    if n_max is None:
        n_max = (case(args.case)[0].n_max if args.case is not None else None) or 8
    options = HbmOptions(n_max=n_max, n_points=args.points, eps_theta=args.eps, eps_dtheta=args.eps)
    runs = dict.fromkeys((p, "up" if a > 0 else "down") for p, a in _sdof_runs(args))  # alpha unused
    out = [harmonic_balance(p, omegas, options, d).to_json() for p, d in runs]
    if args.json:
        _emit(out[0] if len(out) == 1 else out)
        return
    for o in out:
        folds = ", ".join(f"{f['Omega']:.4f}" for f in o["folds"]) or "none"
        print(f"eta {o['eta']:g} Tp {o['Tp']:g} Th {o['Th']:g} zeta {o['zeta']:g} n_max {o['n_max']} "
              f"({o['direction']}); folds at Omega: {folds}")
        print(f"{'Omega':>8s} {'E (45)':>9s} {'mean':>9s}  amplitudes n = 1, 2, 3")
        for q in o["points"]:
            print(f"{q['Omega']:8.4f} {q['E']:9.5f} {q['mean']:9.5f}  "
                  + " ".join(f"{a:8.5f}" for a in q["amplitudes"][:3]))


def _hbm_fig12(args: argparse.Namespace) -> None:
    from .study.hbm_plots import fig12
    from .study.hbm_sweep import compare_cases

    if args.case is not None or args.omega is not None or args.omega_range is not None or any(
            getattr(args, k) is not None for k in _SDOF_FLAGS):
        raise UsageError("--fig12 runs Cases 6-9 as Table 3 has them: drop the other options")
    runs = compare_cases(progress=sys.stderr.isatty() and not args.json)
    path = fig12(args.fig12, runs)
    if args.json:
        _emit([r.to_json() for r in runs])
        return
    for r in runs:
        print(f"Case {r.case} run-{r.direction:4s} Emax sweep {r.Emax_sweep:.3f} at {r.Omega_p_sweep:.3f}, "
              f"HBM (45) {r.Emax_eq45:.3f} at {r.Omega_p_eq45:.3f}, HBM Hilbert {r.Emax_hbm_hilbert:.3f} "
              f"at {r.Omega_p_hbm_hilbert:.3f}; max|dE|/Emax {r.max_rel_diff_eq45:.3f} (45), "
              f"{r.max_rel_diff_hilbert:.3f} (Hilbert, rms {r.rms_rel_diff_hilbert:.3f})")
    print(f"written {path}")


# --- parser -------------------------------------------------------------------------------

def _window(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None


def _positive(text: str) -> float:
    v = _window(text)
    if not v > 0:
        raise argparse.ArgumentTypeError(f"must be > 0: {text!r}")
    return v


def _sdof_param_args(p: argparse.ArgumentParser, case_help: str) -> None:
    """--case or the SDOF parameters one by one (``_sdof_runs`` reads them)."""
    p.add_argument("--case", type=int, help=case_help)
    p.add_argument("--eta", type=_window, help="stage-I / stage-II stiffness ratio (default 1)")
    p.add_argument("--tp", type=_window, help="preload Tp (default 0)")
    p.add_argument("--th", type=_window, help="hysteresis Th (default 0)")
    p.add_argument("--gamma-a", type=_window, help="excitation amplitude (default 0.2)")
    p.add_argument("--zeta", type=_window, help="damping ratio (default 0.015)")


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog=PROG, description=__doc__)
    ap.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = ap.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser("params", help="print the resolved parameter set (SI units)")
    _config_arg(p)
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_params)

    p = sub.add_parser("eig", help="natural frequencies and mode shapes of the linearised model")
    _config_arg(p)
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_eig)

    p = sub.add_parser("simulate", help="run the model over a flywheel input, print the metrics")
    _config_arg(p)
    p.add_argument("--input", default="startup",
                   help="startup | shutdown | CSV with header t_s,omega0_rad_s (or omega0_rpm)")
    p.add_argument("--model", choices=("4dof", "2dof"), default="4dof")
    p.add_argument("--window", nargs=2, type=_window, metavar=("T0", "T1"),
                   help="metrics window in s (default: 0-1.5 s for startup, else all)")
    p.add_argument("--rate-hz", type=_positive, default=1000.0,
                   help="sample rate of the synthetic inputs (Hz)")
    p.add_argument("--h-max", type=_positive, default=4e-5, help="largest substep (s)")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_simulate)

    p = sub.add_parser("bench", help="real-time factor and speed-up over solve_ivp")
    _config_arg(p)
    p.add_argument("--duration", type=_positive,
                   help="simulated seconds (default 30; 60 with --estimate, --analyze)")
    p.add_argument("--estimate", action="store_true",
                   help="time bag-in/bag-out estimation instead (reading, stepping, writing)")
    p.add_argument("--node", action="store_true",
                   help="the live node over DDS: latency p50/p99, rate without drops, CPU")
    p.add_argument("--analyze", action="store_true",
                   help="time analyze on a 60 s 1 kHz estimate bag (made first, outside the timing)")
    p.add_argument("--accuracy", action="store_true",
                   help="the accuracy/cost curve against the exact nonsmooth reference, both "
                        "inputs (bench_accuracy.py)")
    p.add_argument("--plot", type=Path, help="--accuracy: write the curve's figure (PNG) here")
    p.add_argument("--batch-period", type=_window, default=0.0,
                   help="--node: the node's batch_period_s (s)")
    p.add_argument("--record", action="store_true",
                   help="--node: the node records (to a temporary folder), as by default")
    p.add_argument("--baseline", action="store_true",
                   help="--node: then measure a bare rclpy relay the same way, on the node's "
                        "input path (the floor) and on rclpy's executor")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_bench)

    p = sub.add_parser("identify", help="fit parameters to measured natural frequencies")
    _config_arg(p)
    p.add_argument("--targets", type=Path, default=DEFAULT_CONFIG.parent / "table1_targets.yaml",
                   help="modal targets YAML (default: config/table1_targets.yaml, Table 1)")
    p.add_argument("--free", nargs="+", metavar="NAME",
                   help="parameters to fit (default: the targets file's list)")
    p.add_argument("--starts", type=int, default=8, help="optimiser starts")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", type=Path, help="write the identified parameter YAML here")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_identify)

    p = sub.add_parser("synth", help="write a synthetic flywheel bag (as a vehicle publishes it)")
    p.add_argument("kind", choices=("startup", "shutdown"))
    p.add_argument("--out", type=Path, required=True, help="bag directory to create")
    p.add_argument("--rate-hz", type=_positive, default=1000.0)
    p.add_argument("--duration", type=_positive, help="seconds (default: the trace's own)")
    p.set_defaults(func=cmd_synth)

    bag = sub.add_parser("bag", help="inspect or repair rosbag2 bags")
    bsub = bag.add_subparsers(dest="bag_command", required=True, metavar="BAGCOMMAND")
    p = bsub.add_parser("info", help="like ros2 bag info")
    p.add_argument("bag", type=Path)
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_bag_info)
    p = bsub.add_parser("recover", help="rebuild summary, indexes and metadata.yaml")
    p.add_argument("bag", type=Path)
    p.set_defaults(func=cmd_bag_recover)

    p = sub.add_parser("estimate", help="bag in, bag out: run the estimator over a recording")
    p.add_argument("bag", type=Path)
    p.add_argument("--out", type=Path, required=True, help="output bag directory (must not exist)")
    _config_arg(p)
    p.add_argument("--input-topic", help="flywheel topic (default: /flywheel/joint_states)")
    p.add_argument("--joint", default="flywheel", help="joint name in the JointState input")
    p.add_argument("--output-rate-hz", type=_positive,
                   help="output rate, a whole multiple of the input rate (default: input rate)")
    p.add_argument("--output-filter", choices=("mean", "none"), default="mean",
                   help="mean: average over the substeps of each output interval (anti-alias)")
    p.add_argument("--compression", choices=("", "zstd"), default="", help="MCAP chunk compression")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_estimate)

    p = sub.add_parser("analyze", help="plots, spectrograms, order tracks, metrics and an HTML "
                       "report of a bag")
    p.add_argument("bag", type=Path, help="a driveline recording, or a bare flywheel bag")
    p.add_argument("--out", type=Path, required=True, help="folder for the report and figures")
    p.add_argument("--window", nargs=2, type=_window, metavar=("T0", "T1"),
                   help="analysis window in s (default: the detected start-up, else all)")
    _config_arg(p)
    p.add_argument("--stft-window", type=_positive, default=0.128, help="STFT window (s)")
    p.add_argument("--stft-overlap", type=_window, default=0.875,
                   help="STFT overlap, fraction of the window in [0, 1)")
    p.add_argument("--stft-zero-pad", type=int, default=4,
                   help="FFT length as a multiple of the window")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_analyze)

    for name, func, text in (("sweep", cmd_sweep, "metrics against a factor on one parameter "
                              "(Fig. 6), cases in parallel"),
                             ("compare", cmd_compare, "4DOF against the reduced 2DOF model on "
                              "one input (Fig. 7)")):
        p = sub.add_parser(name, help=text)
        _config_arg(p)
        if name == "sweep":
            p.add_argument("--param", required=True, help="parameter name, e.g. K_I")
            p.add_argument("--factor", nargs=2, type=_window, default=(0.0, 2.0),
                           metavar=("F0", "F1"), help="factor range on the base value")
            p.add_argument("--steps", type=int, default=11, help="number of cases")
            p.add_argument("--model", choices=("4dof", "2dof"), default="4dof")
        p.add_argument("--input", default="startup",
                       help="startup | shutdown | CSV with header t_s,omega0_rad_s (or omega0_rpm)")
        p.add_argument("--window", nargs=2, type=_window, metavar=("T0", "T1"),
                       help="metrics window in s (default: 0-1.5 s for startup, else all)")
        p.add_argument("--rate-hz", type=_positive, default=1000.0,
                       help="sample rate of the synthetic inputs (Hz)")
        p.add_argument("--out", type=Path, required=True, help="folder for the figures and tables")
        p.add_argument("--json", action="store_true")
        p.set_defaults(func=func)
    p = sub.add_parser("sdof", help="sweep the dimensionless SDOF clutch model: Emax, Omega_p")
    _sdof_param_args(p, "Table 3 case (10-13: every member, every alpha)")
    p.add_argument("--alpha", type=_positive, help="|sweep rate| (default 0.001)")
    p.add_argument("--direction", choices=("up", "down", "both"),
                   help="run-up, run-down or both (default: up; with --case the paper's)")
    p.add_argument("--omega-start", type=_positive, help="default 0.25 up, 1.8 down")
    p.add_argument("--omega-end", type=_positive, help="default 1.8 up, 0.25 down")
    p.add_argument("--plot", type=Path, metavar="DIR", help="write spectrogram and envelope PNGs")
    p.add_argument("--from-config", type=Path, metavar="YAML",
                   help="map a vehicle parameter set to the SDOF; compare with the 2DOF model")
    p.add_argument("--order", type=int, choices=(2, 4, 6), help="--from-config: engine order (2)")
    p.add_argument("--rpm-per-s", type=_window, help="--from-config: ramp rate (< 0: run-down)")
    p.add_argument("--ripple-rpm", type=_positive,
                   help="--from-config: speed ripple at 750 rpm, falling as 1/speed (40)")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_sdof)

    p = sub.add_parser("paper", help="reproduce the SDOF study: Tables 3A-3C, Figs. 8-11, 13-17")
    p.add_argument("--out", type=Path, required=True, help="directory for tables and figures")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_paper)

    p = sub.add_parser("hbm", help="harmonic balance of the SDOF clutch model (Eqs. 24-45)")
    _sdof_param_args(p, "Table 3 case (6-9: the paper's HBM cases)")
    p.add_argument("--n-max", type=int, help="harmonics besides the mean (default: the case's, else 8)")
    p.add_argument("--points", type=int, default=8192, help="collocation points per period (N)")
    p.add_argument("--eps", type=_window, default=0.005,
                   help="smoothing half-scale of the preload step and friction sign")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--omega", type=_positive, help="one frequency (from the settled response)")
    g.add_argument("--omega-range", type=_positive, nargs=2, metavar=("A", "B"),
                   help="continuation over A..B (default 0.25 1.8)")
    p.add_argument("--steps", type=int, help="frequencies printed over the range (default 32)")
    p.add_argument("--direction", choices=("up", "down", "both"),
                   help="which sweep path to read past folds (default: up; with --case the paper's)")
    p.add_argument("--fig12", type=Path, metavar="DIR",
                   help="instead: HBM vs the slow sweep for Cases 6-9, DIR/fig12.png and the agreement")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_hbm, alpha=None)

    p = sub.add_parser("node", help="the live ROS 2 node driveline_estimator (--ros-args ...)",
                       add_help=False)
    p.set_defaults(func=cmd_node)

    p = sub.add_parser("replay", help="publish a bag with its recorded timing, like ros2 bag play")
    p.add_argument("bag", type=Path)
    p.add_argument("--rate", type=_positive, default=1.0, help="playback speed factor")
    p.add_argument("--clock", action="store_true", help="publish /clock with the bag time")
    p.add_argument("--loop", action="store_true")
    p.add_argument("--start-offset", type=_window, default=0.0, help="skip the first S seconds")
    p.add_argument("--topics", nargs="+", help="only these topics")
    p.add_argument("--remap", nargs="+", metavar="OLD:=NEW", help="publish OLD as NEW")
    p.add_argument("--wait-for-subscribers", type=_window, default=0.0,
                   help="wait up to S seconds for every topic to have a subscriber")
    p.set_defaults(func=cmd_replay)

    p = sub.add_parser("demo", help="the main job: node + replay of bags/startup_demo over DDS")
    p.add_argument("--bag", type=Path, default=DEFAULT_CONFIG.parents[1] / "bags" / "startup_demo")
    p.add_argument("--out", type=Path, default=DEFAULT_CONFIG.parents[1] / "bags" / "recordings")
    p.add_argument("--rate", type=_positive, default=1.0)
    p.set_defaults(func=cmd_demo)
    return ap


def _terminate(signum: int, _frame: object) -> None:
    raise KeyboardInterrupt(f"signal {signum}")


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    ros_args: list[str] = []
    if "--ros-args" in argv:  # everything from --ros-args on belongs to ROS
        i = argv.index("--ros-args")
        argv, ros_args = argv[:i], argv[i:]
    args = build_parser().parse_args(argv)
    args.ros_args = ros_args
    signal.signal(signal.SIGTERM, _terminate)  # unwind like SIGINT: bags get finalised
    try:
        args.func(args)
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted; files closed", file=sys.stderr)
        return 130
    except (ParamError, UsageError, ValueError, OSError, BagError) as exc:
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
