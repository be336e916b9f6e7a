"""fleet: many bags through analyze on a Dask cluster, one table and one page (docs/fleet.md)."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from ..params import load_params
from ._common import UsageError, config_arg, emit, json_arg, positive_int


def _claim(out: Path) -> None:
    """DIR: new, empty, or an earlier fleet run's (resumed); never someone else's folder."""
    from ..fleet.run import MANIFEST

    if not os.path.lexists(out):
        return
    if not out.is_dir():
        raise UsageError(f"--out {out}: is a file; a folder is written there")
    if any(out.iterdir()) and not (out / MANIFEST).is_file():
        raise UsageError(f"--out {out}: exists and is not a fleet folder (no {MANIFEST}); "
                         "choose another")


def cmd_fleet(args: argparse.Namespace) -> None:
    from ..fleet import FleetOptions, expand_inputs, run_fleet
    from ..fleet.inputs import refs
    from ..progress import Count

    if args.scheduler is not None and args.workers is not None:
        raise UsageError("--scheduler and --workers: give one (the cluster has its workers)")
    _claim(args.out)
    bags = refs(expand_inputs(args.bags), args.vehicle_from)  # FleetInputError: a ValueError
    for b in bags:
        if b.path == args.out.resolve() or args.out.resolve() in b.path.parents:
            raise UsageError(f"--out {args.out}: holds the input {b.path}; choose another")
    opts = FleetOptions(args.out, load_params(args.config), args.scheduler, args.workers,
                        args.mode, args.keep_bags, args.force)
    bar = Count(len(bags), "bags", enabled=sys.stderr.isatty() and not args.json, desc="fleet")
    try:
        s = run_fleet(bags, opts, progress=bar.update)
    finally:
        bar.close()
    if args.json:
        emit(s.to_json())
    else:
        print(s.line())
        print(f"written: {args.out / 'fleet.parquet'}, fleet.csv, fleet.html")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("fleet", help="many bags through analyze on a Dask cluster: a report per "
                       "bag, one table (Parquet, CSV) and one page")
    p.add_argument("bags", nargs="+", metavar="BAG_OR_GLOB",
                   help="bags (folders), .mcap/.mf4/.csv files, or quoted globs ('**' recursive)")
    p.add_argument("--out", type=Path, required=True,
                   help="fleet folder: new, or an earlier run's (finished bags are reused)")
    config_arg(p)
    g = p.add_mutually_exclusive_group()
    g.add_argument("--scheduler", metavar="ADDRESS",
                   help="a running Dask scheduler (tcp://host:8786); its workers must see the "
                   "bags and --out under the same paths")
    g.add_argument("--workers", type=positive_int,
                   help="processes of the local cluster (default: the cores)")
    p.add_argument("--mode", choices=("open-loop", "observer"), default="open-loop",
                   help="the model driven by the flywheel speed alone, or the state observer "
                   "(where this version has it)")
    p.add_argument("--keep-bags", action="store_true",
                   help="keep each bare bag's model run as bags/NAME/estimated")
    p.add_argument("--vehicle-from", metavar="PATTERN",
                   help="regular expression searched in each bag's path, with a group "
                   "(?P<vehicle>...) and optionally (?P<date>...) (YYYY-MM-DD or YYYYMMDD); "
                   "default: the bag's metadata (custom_data vehicle_id) and start time")
    p.add_argument("--force", action="store_true",
                   help="redo every bag, also those whose result exists for the same bag, "
                   "configuration and software")
    json_arg(p)
    p.set_defaults(func=cmd_fleet)
