"""warmup: compile (or load from the cache) the kernels before a first real command.

The kernels take the vehicle parameters as an array: one warm-up serves every config."""

from __future__ import annotations

import argparse

from .. import interrupt
from ..params import load_params
from ._common import emit, json_arg


def cmd_warmup(args: argparse.Namespace) -> None:
    from ..warmup import warm_up

    result = warm_up(load_params(), stop=interrupt.requested)
    interrupt.check()  # a signal between stages: the usual "interrupted" line, its status
    if args.json:
        emit(result)
        return
    print(f"kernels ready in {result['wall_s']:.1f} s: {result['compiled']} compiled, "
          f"{result['loaded_from_cache']} loaded from the cache ({result['cache_dir']})")
    ahead = result.get("ahead_of_time", {})
    if "error" in ahead:
        print(f"ahead-of-time kernels not built ({ahead['error']}): numba's JIT serves "
              "every command")
    elif ahead.get("built"):
        print(f"ahead-of-time kernels built in {ahead['wall_s']:.1f} s ({ahead['exports']})")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("warmup", help="compile the estimator's kernels now (make runs it after "
                       "installing), so that the first estimate or stream does not wait")
    json_arg(p)
    p.set_defaults(func=cmd_warmup)
