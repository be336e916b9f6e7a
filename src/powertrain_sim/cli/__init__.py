"""Command line: argument parsing only; every command is a few lines over the layers below.

One module per group of commands, each with a ``register(subparsers)``: ``model`` (params,
eig, simulate), ``bags`` (synth, estimate, bag), ``analysis`` (analyze, sweep, compare,
identify), ``fitting`` (fit, uncertainty), ``sdof`` (sdof, paper, hbm), ``ros`` (node,
replay, demo), ``bench``, ``io`` (import, export), ``fleet``, ``warmup``.

Building the parser imports no command's machinery (numba, scipy, matplotlib, rclpy, the
bag reader): each command imports what it runs when it runs, and library defaults shown
in a subcommand's --help are imported only then (``LibDefault``).
"""

from __future__ import annotations

import argparse
import errno
import gc
import os
import sys
from collections.abc import Sequence
from typing import Any

from .. import interrupt
from ..bag.errors import BagError
from ..params import ParamError
from . import analysis, bags, bench, fitting, fleet, io, model, ros, sdof, warmup
from ._common import PROG, Parser, UsageError

__all__ = ["PROG", "UsageError", "build_parser", "main"]

#: The exit status of a command whose output pipe was closed (128 + SIGPIPE, as the shell
#: reports a tool that SIGPIPE ended).
EXIT_BROKEN_PIPE = 128 + 13


class _Version(argparse._VersionAction):
    """--version, with the version looked up (importlib.metadata) only when it is asked for."""

    def __call__(self, parser: argparse.ArgumentParser, namespace: argparse.Namespace,
                 values: Any, option_string: str | None = None) -> None:
        from .. import __version__

        self.version = f"%(prog)s {__version__}"
        super().__call__(parser, namespace, values, option_string)


def build_parser() -> Parser:
    ap = Parser(prog=PROG, description=__doc__.split("\n", 1)[0])
    ap.add_argument("--version", action=_Version)
    sub = ap.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for group in (model, bench, analysis, fitting, fleet, bags, io, sdof, ros, warmup):
        group.register(sub)
    return ap


def _silence_stdout() -> None:
    """After EPIPE: point stdout at /dev/null, so that the flush at exit does not fail too."""
    try:
        fd = sys.stdout.fileno()
    except (AttributeError, OSError, ValueError):  # not a real file (tests capture it)
        sys.stdout = open(os.devnull, "w")  # noqa: SIM115 (lives as long as the process)
        return
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, fd)
    os.close(devnull)


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    ros_args: list[str] = []
    if "--ros-args" in argv:  # everything from --ros-args on belongs to ROS
        i = argv.index("--ros-args")
        argv, ros_args = argv[:i], argv[i:]
    interrupt.install()  # SIGINT and SIGTERM: a flag; long loops stop at a safe point
    try:
        args = build_parser().parse_args(argv)
        args.ros_args = ros_args
        args.func(args)
        sys.stdout.flush()  # a closed pipe shows here, not at exit
    except (KeyboardInterrupt, interrupt.Interrupted) as exc:
        print(f"{PROG}: interrupted; files closed", file=sys.stderr)
        # The process ends next: spare it the interpreter's final collection of everything
        # numba and the pool left (measured at 2-5 s, longer than the stop itself).
        gc.freeze()
        return exc.exit_code if isinstance(exc, interrupt.Interrupted) else 130
    except BrokenPipeError:  # `powertrain-sim ... | head`: the reader has all it wanted
        _silence_stdout()
        return EXIT_BROKEN_PIPE
    except MemoryError as exc:  # a rate, duration or range asking for more samples than fit
        print(f"{PROG}: error: out of memory ({exc or 'no details'}): ask for fewer samples",
              file=sys.stderr)
        return 2
    except (ParamError, UsageError, ValueError, OSError, BagError) as exc:
        if isinstance(exc, OSError) and exc.errno == errno.EPIPE:
            _silence_stdout()
            return EXIT_BROKEN_PIPE
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        return 2
    return 0
