"""synth, estimate, bag info, bag recover: bags in and out."""

from __future__ import annotations

import argparse
import datetime as dt
from pathlib import Path

from ..fsutil import replacing
from ..params import load_params
from ._common import (
    LibDefault,
    UsageError,
    claim_output,
    config_arg,
    emit,
    end_progress,
    given,
    json_arg,
    lib,
    metrics_window_arg,
    non_negative,
    non_negative_int,
    out_arg,
    param_default,
    positive,
    positive_int,
    progress,
    resolve,
    show_default,
)
from .io import MEASUREMENT_HELP, input_bag, measurement_args


def cmd_synth(args: argparse.Namespace) -> None:
    from ..offline import synth_bag
    from ..signals import shutdown_trace, startup_trace

    if args.kind == "vehicle":
        cmd_synth_vehicle(args)
        return
    for flag in ("truth", "teeth", "noise", "timer_resolution", "seed"):
        if getattr(args, flag) is not None:
            raise UsageError(f"synth {args.kind}: --{flag.replace('_', '-')} is for synth vehicle")
    claim_output(args.out, args.force, folder=True)
    make = startup_trace if args.kind == "startup" else shutdown_trace
    trace = make(**given(args, rate_hz="rate_hz", duration_s="duration"))
    with replacing(args.out):
        n = synth_bag(trace, args.out)
    if args.json:
        emit({"bag": str(args.out), "messages": n, "topic": "/flywheel/joint_states"})
        return
    print(f"{args.out}: {n} messages on /flywheel/joint_states")


def cmd_synth_vehicle(args: argparse.Namespace) -> None:
    from ..sensors import ToothSensor
    from ..truth import synth_vehicle_bag

    if args.truth is None:
        raise UsageError("synth vehicle: --truth TRUTH.yaml is required (the truth's parameters)")
    if not args.truth.is_file():
        raise UsageError(f"--truth {args.truth}: no such file")
    truth = load_params(args.truth)  # a bad YAML: ParamError, one line
    claim_output(args.out, args.force, folder=True, inputs=(args.truth,))
    sensor = ToothSensor(args.teeth or 60,
                         1e-6 if args.timer_resolution is None else args.timer_resolution,
                         2e-6 if args.noise is None else args.noise,
                         0 if args.seed is None else args.seed)
    duration = 2.0 if args.duration is None else args.duration
    with replacing(args.out):
        s = synth_vehicle_bag(truth, args.out, sensor, rate_hz=float(resolve(args.rate_hz)),
                              duration_s=duration, source=args.truth.name)
    if args.json:
        emit(s)
        return
    print(f"{args.out}: {s['samples']} samples of /flywheel/joint_states and "
          f"/clutch_hub/joint_states (tooth sensors: {sensor.teeth} teeth, "
          f"{sensor.timer_resolution_s:g} s timer, {sensor.jitter_s:g} s rms jitter) and the "
          f"truth under /truth/driveline/...")


def cmd_estimate(args: argparse.Namespace) -> None:
    from ..offline import estimate_bag

    claim_output(args.out, args.force, folder=True, inputs=(args.bag,))
    params = load_params(args.config)
    bar = progress(args)
    # a measurement file is imported into a temporary bag first; a failed run keeps the
    # bag it would have replaced
    with input_bag(args) as bag, replacing(args.out):
        res = estimate_bag(bag, args.out, params, input_topic=args.input_topic,
                           **given(args, joint="joint"), output_rate_hz=args.output_rate_hz,
                           average=args.output_filter == "mean", compression=args.compression,
                           progress=bar, hub_topic=args.hub_topic, hub_joint=args.hub_joint,
                           residual_window_s=args.residual_window,
                           metrics_window_s=args.metrics_window,
                           orders_rate_hz=args.orders_rate_hz, mode=args.mode)
        end_progress(bar)
        s = {**res.summary, "input_bag": str(args.bag)}
        if args.json:
            emit({**s, "error": res.error})
        else:
            print(f"{s['output_bag']}: {s['messages_written']} messages, {s['duration_s']:.3f} s "
                  f"of input in {s['wall_s']:.2f} s ({s['real_time_factor']:.0f}x real time)")
            print(f"input: {s['input_counts']}")
            print(f"{'metric':22s} {'since start':>12s} {'last window':>12s}")
            for k, v in s["metrics_since_start"].items():
                print(f"  {k:20s} {v:12.6g} {s['metrics_last_window'].get(k, float('nan')):12.6g}")
            if (hub := s.get("hub")) is not None and hub["residuals"]:
                print(f"hub {hub['topic']}: {hub['residuals']} residuals on /driveline/residuals, "
                      f"rms {hub['residual_rms_rad_s']:.3g} rad/s (largest {hub['residual_window_s']:g} s "
                      f"window rms {hub['residual_window_rms_max_rad_s']:.3g} rad/s)")
        if res.error:
            raise UsageError(res.error)


def cmd_bag_info(args: argparse.Namespace) -> None:
    from ..bag import bag_summary

    info = bag_summary(args.bag)
    if args.json:
        emit(info)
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
    when = dt.datetime.fromtimestamp(ns // 1_000_000_000, tz=dt.UTC)
    return f"{when:%b %e %Y %H:%M:%S}.{ns % 1_000_000_000:09d}"


def cmd_bag_recover(args: argparse.Namespace) -> None:
    from ..bag import recover

    rep = recover(args.bag, force=args.force)
    if rep.rewritten:
        state = (("was complete; rewritten: " if rep.complete else "recovered: ")
                 + ", ".join(rep.rewritten) + " (originals kept as .orig)")
    elif rep.metadata_rewritten:
        state = "files complete; metadata.yaml rebuilt (the old one kept as metadata.yaml.orig)"
    else:
        state = "complete; nothing to do (--force rewrites it)"
    print(f"{rep.bag}: {state}, {rep.messages} messages")
    for topic, n in sorted(rep.topics.items()):
        print(f"  {topic}: {n}")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("synth", help="write a synthetic flywheel bag (as a vehicle publishes it); "
                       "vehicle: a truth model seen through tooth-timing speed sensors")
    p.add_argument("kind", choices=("startup", "shutdown", "vehicle"))
    out_arg(p, "bag directory to create")
    p.add_argument("--rate-hz", type=positive,
                   default=param_default("signals.inputs", "startup_trace", "rate_hz"),
                   help="sample rate (Hz, default %(default)s)")
    p.add_argument("--duration", type=positive,
                   help="seconds (default: the trace's own; vehicle: 2)")
    p.add_argument("--truth", type=Path, help="vehicle: the truth's parameter YAML (required)")
    p.add_argument("--teeth", type=positive_int, help="vehicle: teeth per revolution of both "
                   "speed sensors (default 60)")
    p.add_argument("--noise", type=non_negative, metavar="JITTER_S",
                   help="vehicle: tooth-edge jitter of the sensors (s rms, default 2e-6)")
    p.add_argument("--timer-resolution", type=non_negative, metavar="S",
                   help="vehicle: capture-timer resolution (s, default 1e-6)")
    p.add_argument("--seed", type=non_negative_int, help="vehicle: jitter seed (default 0; "
                   "the hub sensor takes seed + 1)")
    json_arg(p)
    p.set_defaults(func=cmd_synth)

    bag = sub.add_parser("bag", help="inspect or repair rosbag2 bags")
    bsub = bag.add_subparsers(dest="bag_command", required=True, metavar="BAGCOMMAND")
    p = bsub.add_parser("info", help="like ros2 bag info")
    p.add_argument("bag", type=Path)
    json_arg(p)
    p.set_defaults(func=cmd_bag_info)
    p = bsub.add_parser("recover", help="rebuild summary, indexes and metadata.yaml of a bag "
                        "whose recorder was killed (complete files are left alone)")
    p.add_argument("bag", type=Path)
    p.add_argument("--force", action="store_true",
                   help="rewrite complete files too (chunk compression kept, originals kept as .orig)")
    p.set_defaults(func=cmd_bag_recover)

    p = sub.add_parser("estimate", help="bag in, bag out: run the estimator over a recording")
    p.add_argument("bag", type=Path, help=MEASUREMENT_HELP)
    out_arg(p, "output bag directory")
    config_arg(p)
    show_default(p.add_argument("--input-topic", help="flywheel topic (default %(library)s)"),
                 LibDefault(lambda: lib("offline", "INPUT_TOPIC")))
    p.add_argument("--joint", default=param_default("offline", "estimate_bag", "joint"),
                   help="joint name in the JointState input (default %(default)s)")
    p.add_argument("--output-rate-hz", type=positive,
                   help="output rate, a whole multiple of the input rate (default: input rate)")
    p.add_argument("--output-filter", choices=("mean", "none"), default="mean",
                   help="mean: average over the substeps of each output interval (anti-alias)")
    p.add_argument("--compression", choices=("", "zstd"), default="", help="MCAP chunk compression")
    p.add_argument("--hub-topic", help="measured clutch-hub speed topic (default: "
                   "/clutch_hub/joint_states where the bag has it); residuals on /driveline/residuals")
    p.add_argument("--hub-joint", default="clutch_hub_joint",
                   help="joint name of the hub in its JointState (default %(default)s)")
    p.add_argument("--residual-window", type=positive, default=0.2, metavar="S",
                   help="window of the residual's running rms (s, default %(default)s)")
    p.add_argument("--mode", choices=("open-loop", "observer"), default="open-loop",
                   help="open-loop: the model driven by the flywheel speed; observer: corrected "
                        "by the measured hub speed /clutch_hub/joint_states (docs/model.md)")
    measurement_args(p)
    metrics_window_arg(p)
    p.add_argument("--orders-rate-hz", type=non_negative, default=15.0,
                   help="order tracks on driveline/orders about this often (Hz; 0: none; "
                        "default %(default)s)")
    json_arg(p)
    p.set_defaults(func=cmd_estimate)
