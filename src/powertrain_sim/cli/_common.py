"""What the command modules share: errors, argument types, library defaults, outputs."""

from __future__ import annotations

import argparse
import dataclasses
import importlib
import inspect
import json
import os
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from ..params import DEFAULT_CONFIG

PROG = "powertrain-sim"
INPUT_HELP = "startup | shutdown | CSV with header t_s,omega0_rad_s (or omega0_rpm)"


class UsageError(Exception):
    """Bad input from the user: printed as one line, exit status 2."""


class Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are ``UsageError``: ``main`` prints them as its one
    line and returns 2, instead of argparse printing the usage and exiting from inside."""

    def error(self, message: str) -> Any:
        command = self.prog.removeprefix(PROG).strip()
        raise UsageError(f"{command + ': ' if command else ''}{message} (see {self.prog} --help)")


def emit(obj: Any) -> None:
    print(json.dumps(obj, indent=2, allow_nan=False))


def table(result: dict[str, Any], width: int) -> None:
    for k, v in result.items():
        print(f"{k:{width}s} {v}")


# --- defaults that live in the library ------------------------------------------------------

def lib(module: str, name: str) -> Any:
    """``powertrain_sim.<module>.<name>``, imported now (commands import what they run only)."""
    return getattr(importlib.import_module(f"..{module}", __package__), name)


def default_of(obj: Any, param: str) -> Any:
    """The default of a function's parameter or a dataclass's field."""
    if dataclasses.is_dataclass(obj):
        return {f.name: f.default for f in dataclasses.fields(obj)}[param]
    return inspect.signature(obj).parameters[param].default


class LibDefault:
    """An option's default that is the library's own: not copied here, imported only when
    ``--help`` shows it or a command needs the value. ``given`` leaves such options out of
    the call, so the library applies its default itself."""

    def __init__(self, get: Callable[[], Any]) -> None:
        self._get = get

    @property
    def value(self) -> Any:
        return self._get()

    def __str__(self) -> str:  # as --help shows it
        v = self.value
        return " ".join(map(_show, v)) if isinstance(v, tuple) else _show(v)


def _show(v: Any) -> str:
    return f"{v:g}" if isinstance(v, float) else str(v)


def param_default(module: str, obj: str, param: str) -> LibDefault:
    return LibDefault(lambda: default_of(lib(module, obj), param))


def show_default(action: argparse.Action, value: LibDefault) -> None:
    """For an option whose default is None (the library then picks one): ``%(library)s`` in
    its help shows ``value`` (argparse expands any attribute of the action there)."""
    action.library = value  # type: ignore[attr-defined]


def is_given(value: Any) -> bool:
    """The user gave the option (it is neither None nor a ``LibDefault``)."""
    return value is not None and not isinstance(value, LibDefault)


def resolve(value: Any) -> Any:
    return value.value if isinstance(value, LibDefault) else value


def given(args: argparse.Namespace, **names: str) -> dict[str, Any]:
    """``{keyword: args.<option>}`` for the options the user gave (``keyword=option``):
    those left at a ``LibDefault`` or None are left to the library's defaults."""
    return {kw: getattr(args, opt) for kw, opt in names.items() if is_given(getattr(args, opt))}


# --- argument types -------------------------------------------------------------------------

def number(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None


def _checked(kind: Callable[[str], Any], ok: Callable[[Any], bool], what: str) -> Callable:
    def parse(text: str) -> Any:
        v = kind(text)
        if not ok(v):
            raise argparse.ArgumentTypeError(f"must be {what}: {text!r}")
        return v
    parse.__name__ = kind.__name__  # argparse names the type in its messages
    return parse


def integer(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a whole number: {text!r}") from None


positive = _checked(number, lambda v: v > 0 and v != float("inf"), "> 0 and finite")
non_negative = _checked(number, lambda v: 0 <= v < float("inf"), ">= 0 and finite")
finite = _checked(number, lambda v: abs(v) < float("inf"), "finite")
positive_int = _checked(integer, lambda v: v > 0, ">= 1")
non_negative_int = _checked(integer, lambda v: v >= 0, ">= 0")


def metrics_window_arg(p: argparse.ArgumentParser) -> None:
    """``--metrics-window S``: the sliding window of the metric topics (s)."""
    p.add_argument("--metrics-window", type=positive, default=1.5, metavar="S",
                   help="sliding window of the running metrics (s, default %(default)s)")


def window_pair(w: Sequence[float], flag: str = "--window") -> tuple[float, float]:
    if not w[0] < w[1]:
        raise UsageError(f"{flag} {w[0]:g} {w[1]:g}: T0 must be below T1")
    return float(w[0]), float(w[1])


def config_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument("--config", type=Path, default=DEFAULT_CONFIG,
                   help="vehicle parameter YAML (default: config/truck_4dof.yaml)")


def json_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument("--json", action="store_true", help="print the result as JSON")


def progress(args: argparse.Namespace) -> Any:
    """A progress bar on a terminal (a ``(done, total)`` callback), unless the output is
    JSON; None where there is none. ``end_progress`` closes it."""
    from ..progress import Stages

    if not sys.stderr.isatty() or getattr(args, "json", False):
        return None
    return Stages([(args.command, 1.0)], enabled=True)


def stages(args: argparse.Namespace, names: Sequence[str] | Sequence[tuple[str, float]]) -> Any:
    """A bar over the command's stages (names, or (name, weight)): drawn on a terminal
    unless the output is JSON, else every call is a no-op."""
    from ..progress import Stages

    parts = [(n, 1.0) if isinstance(n, str) else n for n in names]
    return Stages(parts, enabled=sys.stderr.isatty() and not getattr(args, "json", False),
                  desc=args.command)


def end_progress(bar: Any) -> None:
    if bar is not None:
        bar.close()


# --- the flywheel input of simulate, sweep and compare --------------------------------------

def input_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--input", default="startup", help=INPUT_HELP)
    p.add_argument("--window", nargs=2, type=finite, metavar=("T0", "T1"),
                   help="metrics window in s (default: 0-1.5 s for startup, else all)")
    p.add_argument("--rate-hz", type=positive,
                   default=param_default("signals.inputs", "startup_trace", "rate_hz"),
                   help="sample rate of the synthetic inputs (Hz, default %(default)s)")


def trace_window(args: argparse.Namespace) -> tuple[Any, tuple[float, float]]:
    """The input of --input and the metrics window (--window, else 0-1.5 s for the start-up,
    else the whole input)."""
    from ..paper import STARTUP_WINDOW
    from ..signals import load_trace, shutdown_trace, startup_trace

    rate = given(args, rate_hz="rate_hz")
    if args.input == "startup":
        trace = startup_trace(**rate)
    elif args.input == "shutdown":
        trace = shutdown_trace(**rate)
    else:
        trace = load_trace(args.input)
    if args.window is not None:
        window = window_pair(args.window)
    elif args.input == "startup":
        window = STARTUP_WINDOW
    else:
        window = (float(trace.t[0]), float(trace.t[-1]))
    return trace, window


# --- outputs: never replace the user's files without --force --------------------------------

def out_arg(p: argparse.ArgumentParser, help: str, required: bool = True,
            flag: str = "--out", **kw: Any) -> None:
    p.add_argument(flag, type=Path, required=required, help=help, **kw)
    p.add_argument("--force", action="store_true",
                   help=f"replace what {flag} names if it exists (else: refused)")


def _within(inner: Path, outer: Path) -> bool:
    return inner == outer or outer in inner.parents


def claim_output(path: Path, force: bool, *, folder: bool, flag: str = "--out",
                 inputs: Sequence[Path] = ()) -> None:
    """Refuse, before any work, an output that would replace the user's files without
    --force, a folder where a file is written or the reverse, and an output that holds an
    input or the working directory (replacing it would remove them)."""
    here = path.resolve()
    for src in (*inputs, Path.cwd()):
        if _within(src.resolve(), here):
            what = "the working directory" if src == Path.cwd() else str(src)
            raise UsageError(f"{flag} {path}: holds {what}; choose another path")
    if not os.path.lexists(path):
        return
    if path.is_dir() != folder:
        raise UsageError(f"{flag} {path}: is {'a file' if folder else 'a directory'}; "
                         f"{'a folder' if folder else 'a file'} is written there")
    if folder and not any(path.iterdir()):
        return  # an empty folder holds nothing to lose
    if not force:
        raise UsageError(f"{flag} {path}: exists{' and is not empty' if folder else ''}; "
                         "--force replaces it")
