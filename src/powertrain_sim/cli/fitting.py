"""fit, uncertainty: parameters from a recording with a measured hub speed; Monte Carlo bands."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

from ..fsutil import replacing
from ..params import DEFAULT_CONFIG, UNITS, ParamError, load_params
from ._common import (
    LibDefault,
    claim_output,
    config_arg,
    emit,
    finite,
    input_args,
    json_arg,
    lib,
    non_negative,
    non_negative_int,
    out_arg,
    positive,
    positive_int,
    resolve,
    trace_window,
    window_pair,
)
from .io import input_bag, measurement_args

if TYPE_CHECKING:
    from ..fit.sensed import WheelSensors


def cmd_fit(args: argparse.Namespace) -> None:
    from ..fit import HubFeatures, check_free, fit, read_recording
    from ..fit.features import within
    from ..fit.sensed import SensedFeatures
    from ..fit.yamlout import write_fitted

    free = check_free(args.free)  # an unknown name: one line, before anything is read
    span = window_pair(args.span, "--span") if args.span is not None else None
    claim_output(args.out, args.force, folder=False, inputs=(args.bag,))
    base = load_params(args.config)
    with input_bag(args) as bag:
        rec = read_recording(bag, args.input_topic, args.joint)
        sensors = _sensors(args, bag)
    inside = within(rec, span) if span else rec  # a span without samples: one line
    feats: HubFeatures | SensedFeatures
    if sensors is not None:  # the model runs from the recording's start, compared in the span
        feats = SensedFeatures(rec, sensors, span, resolve(args.window_s))
    else:
        feats = HubFeatures(inside, resolve(args.window_s))
    result = fit(base, feats, free, max_rel_sigma=resolve(args.max_rel_sigma))
    write_fitted(args.config, result, args.bag.name, args.out)
    if args.json:
        emit({**result.to_json(), "written": str(args.out)})
        return
    seen = "through the speed sensors" if result.observation == "sensor" else "as speeds"
    print(f"{args.bag}: {result.features} windows of {result.window_s * 1e3:g} ms ({seen}), "
          f"residual rms {result.noise_rms:.3g} rad/s, {result.evaluations} model runs")
    for n, v in result.fitted.items():
        tag = " (given the held parameters)" if n in result.conditional else ""
        print(f"  {n:8s} {v:<12.6g} +- {result.std[n]:.3g} {UNITS[n]}{tag}")
    for c in result.combinations:
        print(f"  not identifiable: {c.describe()}; held {', '.join(c.held)} at the base value")
    print(f"written: {args.out}")


def _sensors(args: argparse.Namespace, bag: Path) -> WheelSensors | None:
    """The speed sensors to fit through (``--observe``): the command line's, else the bag's
    record; None: compare the model's speed as it is."""
    from ..fit.sensed import WheelSensors, bag_sensors
    from ..sensors import ToothSensor

    if args.observe == "speed":
        return None
    if args.teeth is not None:
        s = ToothSensor(args.teeth, args.timer_resolution_s, args.jitter_s, None, args.stamp)
        return WheelSensors(s, s)
    found = bag_sensors(bag)
    if found is None and args.observe == "sensor":
        raise ParamError(f"{args.bag}: --observe sensor needs the sensors: the bag records none "
                         "(powertrain_sim.sensors); give --teeth N")
    return found


def cmd_uncertainty(args: argparse.Namespace) -> None:
    from ..uncertainty import load_spec, run_monte_carlo
    from ..uncertainty.report import write_bands

    if args.out is not None:
        claim_output(args.out, args.force, folder=True)
    params = load_params(args.config)
    spec = load_spec(args.config)
    trace, window = trace_window(args)
    res = run_monte_carlo(params, spec, args.input, trace, window, samples=args.samples,
                          seed=args.seed, workers=args.workers)
    files: list[str] = []
    if args.out is not None:
        with replacing(args.out):
            files = [str(f) for f in write_bands(res, args.out)]
    out = {**res.to_json(), "files": files}
    if args.json:
        emit(out)
        return
    print(f"{res.samples} samples (seed {res.seed}) over {', '.join(res.varied) or 'nothing'}"
          + ("" if res.input_varied else "; the input as given (a measured trace)"))
    print(f"{'quantity':22s} {'5 %':>10s} {'50 %':>10s} {'95 %':>10s}")
    for k, b in out["bands"].items():
        print(f"{k:22s} {b['p05']:10.4g} {b['p50']:10.4g} {b['p95']:10.4g}")
    if files:
        print(f"written: {args.out / 'report.html'} and {len(files) - 1} more files")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("fit", help="fit parameters to a recording with a measured hub speed")
    p.add_argument("bag", type=Path, help="a rosbag2 bag with /clutch_hub/joint_states, or a "
                   "measurement file (.mf4, .csv) with a hub channel")
    p.add_argument("--free", nargs="+", required=True, metavar="NAME",
                   help="parameters to fit (names as in the config YAML)")
    p.add_argument("--config", type=Path, default=DEFAULT_CONFIG,
                   help="base parameter YAML (default: config/truck_4dof.yaml)")
    out_arg(p, "the fitted parameter YAML (the base with the new values, commented)")
    p.add_argument("--input-topic", help="flywheel topic (default /flywheel/joint_states)")
    p.add_argument("--joint", default="flywheel", help="flywheel joint (default %(default)s)")
    p.add_argument("--span", nargs=2, type=finite, metavar=("T0", "T1"),
                   help="fit only this span, s from the recording's start (default: all); "
                   "one without branch jumps: docs/analysis.md")
    p.add_argument("--window-s", type=positive,
                   default=LibDefault(lambda: lib("fit.features", "WINDOW_S")),
                   help="averaging window of the residual features (s, default %(default)s)")
    p.add_argument("--max-rel-sigma", type=positive,
                   default=LibDefault(lambda: lib("fit.solve", "MAX_REL_SIGMA")),
                   help="a direction with a larger relative one-sigma is not identifiable "
                   "(default %(default)s)")
    g = p.add_argument_group("speed sensors (docs/analysis.md: fitting through the sensors)")
    g.add_argument("--observe", choices=("auto", "sensor", "speed"), default="auto",
                   help="compare the hub speed through the tooth-timing sensor models "
                   "(sensor) or as the model's speed (speed); auto (default): sensor where "
                   "the bag records its sensors or --teeth is given")
    g.add_argument("--teeth", type=positive_int, metavar="N",
                   help="teeth per revolution of both wheels' pickups (default: the bag's record)")
    g.add_argument("--stamp", choices=("middle", "end"), default="middle",
                   help="with --teeth: a speed is stamped at its tooth period's middle or end")
    g.add_argument("--jitter-s", type=non_negative, default=0.0, metavar="S",
                   help="with --teeth: edge jitter, s rms (adds the flywheel's noise to sigma)")
    g.add_argument("--timer-resolution-s", type=non_negative, default=0.0, metavar="S",
                   help="with --teeth: the capture timer's tick, s")
    measurement_args(p)
    json_arg(p)
    p.set_defaults(func=cmd_fit)

    p = sub.add_parser("uncertainty", help="Monte Carlo bands of the metrics over the "
                       "estimated parameters and the input (cases in parallel)")
    config_arg(p)
    input_args(p)
    p.add_argument("--samples", type=positive_int, required=True, help="Monte Carlo samples")
    p.add_argument("--seed", type=non_negative_int, default=0, help="of the draws (default 0)")
    p.add_argument("--workers", type=positive_int, help="processes (default: the cores)")
    out_arg(p, "folder for the band plot and report.html", required=False)
    json_arg(p)
    p.set_defaults(func=cmd_uncertainty)
