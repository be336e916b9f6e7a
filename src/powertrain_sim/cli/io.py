"""import, export: measurement files (MDF4, CSV) into input bags; bags out to Parquet, CSV,
MDF4. And the option group every offline command that takes a bag has for a measurement
file given in its place (``measurement_args``, ``input_bag``)."""

from __future__ import annotations

import argparse
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from ..fsutil import replacing
from ._common import UsageError, claim_output, emit, json_arg, out_arg

MEASUREMENT_HELP = "a rosbag2 bag, or a measurement file (.mf4, .csv) imported on the way"


def measurement_args(p: argparse.ArgumentParser, prefix: str = "") -> None:
    """The channel choice of a measurement file (docs/io.md: the default search)."""
    g = p.add_argument_group("measurement files (.mf4, .csv)")
    g.add_argument(f"--{prefix}channel-flywheel", metavar="NAME", dest="channel_flywheel",
                   help="flywheel speed channel (default: searched by name)")
    g.add_argument(f"--{prefix}channel-hub", metavar="NAME", dest="channel_hub",
                   help="measured clutch hub speed channel (default: searched by name, optional)")
    g.add_argument(f"--{prefix}units", choices=("rpm", "rad_s"), dest="units",
                   help="the speeds' unit (default: from the channel's unit or name)")
    g.add_argument(f"--{prefix}time-channel", metavar="NAME", dest="time_channel",
                   help="CSV: the time column; MDF4: a channel of times in s (default: the master)")


def _options(args: argparse.Namespace) -> Any:
    from ..io import ImportOptions

    return ImportOptions(flywheel=getattr(args, "channel_flywheel", None),
                         hub=getattr(args, "channel_hub", None),
                         units=getattr(args, "units", None),
                         time_channel=getattr(args, "time_channel", None))


@contextmanager
def input_bag(args: argparse.Namespace, attr: str = "bag") -> Iterator[Path]:
    """``args.<attr>`` as a bag: itself, or the measurement file imported into a temporary
    bag (removed at the end)."""
    from ..io import open_input

    with open_input(getattr(args, attr), _options(args)) as bag:
        yield bag


def cmd_import(args: argparse.Namespace) -> None:
    from ..io import import_measurement

    claim_output(args.out, args.force, folder=True, inputs=(args.file,))
    with replacing(args.out):
        s = import_measurement(args.file, args.out, _options(args))
    if args.json:
        emit(s)
        return
    hub = (f", hub {s['hub_channel']!r} ({s['hub_samples']} samples, {s['hub']})"
           if s["hub_channel"] else ", no hub channel")
    print(f"{s['output_bag']}: {s['samples']} samples of {s['flywheel_channel']!r} "
          f"({s['flywheel_unit']}) over {s['duration_s']:.3f} s at {s['rate_hz']:.6g} Hz{hub}")
    print(f"start {s['start_ns']} ns ({s['start_source']}); NaN: {s['nan_samples']} samples in "
          f"{s['nan_gaps']} gaps (longest {s['longest_gap_s']:.6g} s), left out; "
          f"{s['nonuniform_intervals']} non-uniform intervals (kept)")


def cmd_export(args: argparse.Namespace) -> None:
    from ..io import export_bag
    from ..io.export import FORMATS

    fmt = FORMATS.get(args.out.suffix.lower())
    if fmt is None:  # before a measurement file is imported for nothing
        raise UsageError(f"--out {args.out}: the suffix names the format: .parquet, .csv or .mf4")
    claim_output(args.out, args.force, folder=fmt in ("parquet", "csv") and not args.wide,
                 inputs=(args.bag,))
    with input_bag(args) as bag, replacing(args.out):
        s = export_bag(bag, args.out, args.topics, args.wide, args.config)
    s["bag"] = str(args.bag)
    if args.json:
        emit(s)
        return
    for topic, t in s["tables"].items():
        print(f"{topic}: {t['rows']} rows, {', '.join(t['columns'])}")
    print(f"written: {args.out} ({s['format']}{', wide' if s['wide'] else ''}, "
          f"{len(s['files'])} file{'s' if len(s['files']) != 1 else ''})")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("import", help="a measurement file (MDF4, CSV) into a flywheel input bag")
    p.add_argument("file", type=Path, help=".mf4 (ASAM MDF4) or .csv")
    out_arg(p, "bag directory to create")
    measurement_args(p)
    json_arg(p)
    p.set_defaults(func=cmd_import)

    p = sub.add_parser("export", help="a bag's input, states, metrics and events to Parquet, "
                       "CSV or MDF4")
    p.add_argument("bag", type=Path, help=MEASUREMENT_HELP)
    out_arg(p, "FILE.parquet, FILE.csv (a folder of one file per topic, or one file with "
            "--wide) or FILE.mf4 (one channel group per topic)")
    p.add_argument("--topics", nargs="+", metavar="TOPIC", help="only these tables (default: all)")
    p.add_argument("--wide", action="store_true",
                   help="one table at the output rate instead of one per topic")
    p.add_argument("--config", type=Path, help="parameters for a bag that does not record its own")
    measurement_args(p)
    json_arg(p)
    p.set_defaults(func=cmd_export)


