"""bench SUBCOMMAND: one per module of ``powertrain_sim.bench``.

A new benchmark is a module there with a ``run_*`` function returning a dict and a
``DURATION_S`` default, and one ``Benchmark`` line in ``BENCHMARKS``.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import Any

from ..bench import NODE_INPUTS
from ..params import load_params
from ._common import (
    LibDefault,
    config_arg,
    default_of,
    emit,
    given,
    json_arg,
    lib,
    non_negative,
    positive,
    positive_int,
    table,
)


def _no_options(p: argparse.ArgumentParser) -> None:
    pass


def _node_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--batch-period", type=non_negative,
                   default=LibDefault(lambda: default_of(lib("bench.node", "run_node_bench"),
                                                         "batch_period_s")),
                   help="the node's batch_period_s (s, default %(default)s)")
    p.add_argument("--record", action="store_true",
                   help="the node records (to a temporary folder), as by default")
    p.add_argument("--baseline", action="store_true",
                   help="then measure a bare rclpy relay the same way, on the node's input "
                        "path (the floor) and on rclpy's executor, and the machine's own "
                        "tail (a paced loop of pure Python, 10 s)")
    p.add_argument("--foxglove", action="store_true",
                   help="then measure the node again with its Foxglove server on "
                        "(foxglove_port) and one client subscribed to everything")
    p.add_argument("--observer", action="store_true",
                   help="then measure the node in observer mode (estimator_mode observer) at "
                        "1 kHz, with a hub speed publisher beside the flywheel's")
    p.add_argument("--input", choices=NODE_INPUTS, default=NODE_INPUTS[0],
                   help="the published flywheel (and hub) speed: engine, a 4-cylinder's idle "
                        "with its firing ripple and the model's hub response with sensor "
                        "noise; sawtooth, the stress input of the earlier figures (default "
                        "%(default)s)")
    p.add_argument("--orders", choices=("on", "off", "both"), default="on",
                   help="the node's order tracking (orders_rate_hz default, or 0); both: "
                        "measure the node with it, then without it, in one run (default on)")


def _startup_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--repeats", type=positive_int,
                   default=LibDefault(lambda: lib("bench.startup", "REPEATS")),
                   help="timed runs of each command after its untimed warm run (median; "
                        "default %(default)s)")
    p.add_argument("--cold", action="store_true",
                   help="also time `warmup` in an empty numba cache (a fresh machine's first "
                        "run, tens of seconds), then the first estimate there")


def _startup_kwargs(args: argparse.Namespace) -> dict[str, Any]:
    return {**given(args, repeats="repeats"), "cold": args.cold}


def _stepper_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--repeats", type=positive_int,
                   default=LibDefault(lambda: lib("bench.stepper", "REPEATS")),
                   help="timed runs of the long stepper run, the best kept (4x that of the "
                        "short one, up to 3 of each scipy tolerance; default %(default)s)")


def _accuracy_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--plot", type=Path, help="also write the curve's figure (PNG) here")


def _fleet_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--bags", type=positive_int,
                   default=LibDefault(lambda: lib("bench.fleet", "BAGS")),
                   help="synthetic bags (default %(default)s)")


def _plot_curve(result: dict[str, Any], args: argparse.Namespace) -> None:
    if args.plot is not None:
        lib("bench.accuracy", "plot_curve")(result, str(args.plot))


def _node_kwargs(args: argparse.Namespace) -> dict[str, Any]:
    return {**given(args, batch_period_s="batch_period"), "record": args.record,
            "baseline": args.baseline, "foxglove": args.foxglove, "orders": args.orders,
            "observer": args.observer, "input_kind": args.input}


@dataclass(frozen=True)
class Benchmark:
    name: str
    help: str
    function: str  # powertrain_sim.bench.<name>.<function>(params?, <duration>=..., **extra)
    width: int = 26  # of the key column in the text output
    vehicle: bool = True  # takes the parameter set of --config as its first argument
    duration: str = "duration_s"  # the function's keyword for --duration
    duration_help: str = "simulated seconds"
    options: Callable[[argparse.ArgumentParser], None] = _no_options
    extra: Callable[[argparse.Namespace], dict[str, Any]] = lambda _args: {}
    after: Callable[[dict[str, Any], argparse.Namespace], None] = lambda _r, _a: None


BENCHMARKS = (
    Benchmark("stepper", "real-time factor and speed-up over solve_ivp at equal accuracy",
              "run_bench", options=_stepper_options,
              extra=lambda args: given(args, repeat="repeats")),
    Benchmark("estimate", "bag in, bag out on a synthetic 1 kHz bag (reading, stepping, "
              "writing)", "run_estimate_bench"),
    Benchmark("node", "the live node over DDS: latency p50/p99, rate without drops, CPU",
              "run_node_bench", width=34, vehicle=False, duration="seconds",
              duration_help="seconds of the stream at each rate",
              options=_node_options, extra=_node_kwargs),
    Benchmark("analyze", "analyze on a 60 s 1 kHz estimate bag (made first, outside the timing)",
              "run_analyze_bench"),
    Benchmark("window", "sliding-window metrics per row for three window lengths, order "
              "tracker per row and per column", "run_window_bench", width=40),
    Benchmark("accuracy", "the accuracy/cost curve against the exact nonsmooth reference on "
              "both inputs", "run_accuracy_bench", width=34, duration="rtf_duration_s",
              duration_help="seconds of input behind the real-time factors",
              options=_accuracy_options, after=_plot_curve),
    Benchmark("lifecycle", "the managed node's transitions over DDS: configure, activate, "
              "deactivate, cleanup, shutdown round trips", "run_lifecycle_bench", vehicle=False,
              duration="cycles", duration_help="activate/deactivate cycles"),
    Benchmark("observer", "state observer vs open loop on in-memory truth cases (20 %% off "
              "parameters, noisy hub speed): dtheta01 rms error ratio, 2-sigma coverage, cost "
              "per sample", "run_observer_bench", width=28,
              duration_help="seconds of each truth case"),
    Benchmark("io", "import of a 1 kHz MDF4 and CSV start-up, export of its estimate to "
              "Parquet, CSV and MDF4", "run_io_bench"),
    Benchmark("startup", "whole commands, each a new process: --help, params --json, estimate "
              "of a 10 s and a long bag (median of warm runs)", "run_startup_bench", width=40,
              vehicle=False, duration_help="seconds of the long estimate bag",
              options=_startup_options, extra=_startup_kwargs),
    Benchmark("fleet", "fleet on a local Dask cluster, 1 and 2 workers: bag-seconds per wall "
              "second, the distribution's overhead per bag", "run_fleet_bench", width=38,
              duration_help="seconds of each synthetic bag", options=_fleet_options,
              extra=lambda args: given(args, bags="bags")),
)


def cmd_bench(args: argparse.Namespace) -> None:
    b: Benchmark = args.benchmark
    if b.name not in ("startup", "node", "lifecycle"):  # those time other processes
        # kernels timed in this process run as the live path runs them: numba's dispatchers,
        # without the ahead-of-time exports' check of every call's arguments
        from .._jit import realize

        realize()
    run = lib(f"bench.{b.name}", b.function)  # bench.node imports rclpy: only when it runs
    first = (load_params(args.config),) if b.vehicle else ()
    result = run(*first, **given(args, **{b.duration: "duration"}), **b.extra(args))
    b.after(result, args)
    if args.json:
        emit(result)
    else:
        table(result, b.width)


def register(sub: argparse._SubParsersAction) -> None:
    bench = sub.add_parser("bench", help="benchmarks: stepper, estimate, node, analyze, accuracy, "
                           "lifecycle, io, observer, startup, fleet")
    bsub = bench.add_subparsers(dest="bench_command", required=True, metavar="BENCHMARK")
    for b in BENCHMARKS:
        p = bsub.add_parser(b.name, help=b.help)
        if b.vehicle:
            config_arg(p)
        p.add_argument("--duration", type=positive,
                       default=LibDefault(partial(lib, f"bench.{b.name}", "DURATION_S")),
                       help=f"{b.duration_help} (default %(default)s)")
        b.options(p)
        json_arg(p)
        p.set_defaults(func=cmd_bench, benchmark=b)
