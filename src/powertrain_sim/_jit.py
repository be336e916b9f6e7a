"""The package's ``njit``: numba is imported when a kernel is first compiled or loaded from
numba's cache, and a kernel built ahead of time is called without numba at all.

Why: importing numba and loading cached kernels costs ~1 s of every command that steps
the model (docs/performance.md, Start-up), more than ``estimate`` of a 10 s bag spends on
its work. ``warmup`` (run by the set-up command) therefore also builds the kernels that
Python calls on ``estimate``'s path into one extension module (``numba.pycc``, from the
same functions and the same types as the JIT versions: the same frames bit for bit,
tested), kept beside numba's cache under the hash of the package source, with a manifest
of each export's argument types.

How a call goes: a ``Kernel`` (what ``njit`` returns before numba is imported) calls its
ahead-of-time export when every argument has exactly the type the export was built for
(pycc's wrappers convert silently: an int64 array taken as float64 would be a wrong
number, a float32 one a native crash); any other call, a missing or stale module, or
``POWERTRAIN_SIM_NO_AOT=1`` imports numba (``realize``), which turns every kernel into numba's
dispatcher, in the modules' globals too, so that compiled callers see dispatchers.
"""

from __future__ import annotations

import json
import os
import sys
import threading
from collections.abc import Callable
from importlib.machinery import EXTENSION_SUFFIXES, ExtensionFileLoader
from importlib.util import module_from_spec, spec_from_file_location
from pathlib import Path
from typing import Any, TypeVar

import numpy as np

F = TypeVar("F", bound=Callable[..., Any])
AOT_MODULE = "powertrain_sim_kernels"
MANIFEST = "manifest.json"
#: the kernels Python calls on ``estimate``'s path (docs/performance.md, Start-up)
AHEAD = ("elements.modes.stage_bounds", "models.fourdof.spring", "models.fourdof.write_frame",
         "models.fourdof.mode_of", "models.records.frame_records", "signals.metrics._t_abs_max",
         "signals.metrics._accumulate", "integrate.kernel.advance", "integrate.kernel.prefill",
         "signals.window._slide", "bag.cdr_kernels.fill_rows", "outputs._encode_rows",
         "signals.orders._fill")

_kernels: list[Kernel] = []
_hooks: list[Callable[[], None]] = []
_lock = threading.RLock()
_realized = False
_ahead: dict[str, list[tuple[Callable[..., Any], tuple[Any, ...]]]] | None = None


def njit(**options: Any) -> Callable[[F], F]:
    """``numba.njit(**options)``, deferred (see the module's text)."""

    def wrap(fn: F) -> F:
        with _lock:
            if _realized:
                import numba

                return numba.njit(**options)(fn)
            kernel = Kernel(fn, options)
            _kernels.append(kernel)
            return kernel  # type: ignore[return-value]

    return wrap


def on_realize(hook: Callable[[], None]) -> None:
    """Run ``hook`` once numba is imported, before any kernel becomes a dispatcher (numba
    extensions such as ``overload``, which must exist before a kernel is typed)."""
    with _lock:
        if _realized:
            hook()
        else:
            _hooks.append(hook)


def realized() -> bool:
    """Whether numba is imported and every kernel is its dispatcher."""
    return _realized


def kernels() -> list[Kernel]:
    """Every kernel decorated before numba was imported."""
    return list(_kernels)


def forget_ahead() -> None:
    """Look for the ahead-of-time module again at the next call (after a build)."""
    global _ahead
    _ahead = None


def realize() -> None:
    """Import numba and make every kernel numba's dispatcher (idempotent)."""
    global _realized
    with _lock:
        if _realized:
            return
        import numba

        for hook in _hooks:
            hook()
        for kernel in _kernels:
            kernel.dispatcher = numba.njit(**kernel.options)(kernel.py_func)
        by_id = {id(k): k.dispatcher for k in _kernels}
        for name, module in list(sys.modules.items()):
            if name.startswith("powertrain_sim") and module is not None:
                space = vars(module)
                for key, value in list(space.items()):
                    if type(value) is Kernel:
                        space[key] = by_id[id(value)]
        _realized = True


class Kernel:
    """A kernel before numba is imported: calls its ahead-of-time export where one fits the
    arguments, else numba's dispatcher (``realize``)."""

    def __init__(self, py_func: Callable[..., Any], options: dict[str, Any]) -> None:
        self.py_func = py_func
        self.options = options
        self.dispatcher: Any = None
        module = py_func.__module__.removeprefix("powertrain_sim.")
        self.name = f"{module}.{py_func.__name__}"
        self.__name__ = py_func.__name__
        self.__doc__ = py_func.__doc__

    def __call__(self, *args: Any, **kwargs: Any) -> Any:
        if self.dispatcher is None and not kwargs:
            for fn, spec in ahead().get(self.name, ()):
                if _fits(args, spec):
                    return fn(*args)
        realize()
        return self.dispatcher(*args, **kwargs)


def _fits(args: tuple[Any, ...], spec: tuple[Any, ...]) -> bool:
    """Whether ``args`` have exactly the types of ``spec`` (``_spec`` of the export's
    signature): numba would type them the same, so the export is the JIT's version."""
    if len(args) != len(spec):
        return False
    for a, s in zip(args, spec, strict=True):
        kind = s[0]
        if kind == "a":  # ("a", dtype char, ndim, read-only allowed)
            if (type(a) is not np.ndarray or a.dtype.char != s[1] or a.ndim != s[2]
                    or not a.flags.c_contiguous or not (s[3] or a.flags.writeable)
                    or not a.flags.aligned):
                return False
        elif kind == "f":
            if type(a) is not float and type(a) is not np.float64:
                return False
        elif kind == "i":
            if type(a) is not int and type(a) is not np.int64:
                return False
        elif kind == "t":
            if type(a) is not tuple or not _fits(a, s[1]):
                return False
        else:
            return False
    return True


def _spec(ty: Any) -> Any:
    """The argument check of one numba type (JSON-able); ValueError where none is made."""
    from numba.core import types

    if isinstance(ty, types.Array):
        if ty.layout != "C" or not ty.aligned:
            raise ValueError(f"no ahead-of-time check for {ty}")
        return ["a", np.dtype(str(ty.dtype)).char, ty.ndim, not ty.mutable]
    if ty == types.float64:
        return ["f"]
    if ty == types.int64:
        return ["i"]
    if isinstance(ty, (types.Tuple, types.UniTuple)):
        return ["t", [_spec(t) for t in ty.types]]
    raise ValueError(f"no ahead-of-time check for {ty}")


def _freeze(spec: Any) -> Any:
    if isinstance(spec, list):
        return tuple(_freeze(s) for s in spec)
    return spec


def folder() -> Path:
    """Where the ahead-of-time module of this source lives (beside numba's cache)."""
    from ._jitcache import own_dir, source_digest

    # NUMBA_CACHE_DIR: ours or the user's, as _jitcache.configure left it at the import
    return Path(os.environ.get("NUMBA_CACHE_DIR") or own_dir()) / f"aot_{source_digest()[:16]}"


def ahead() -> dict[str, list[tuple[Callable[..., Any], tuple[Any, ...]]]]:
    """The exports of the ahead-of-time module by kernel name ({} where there is none)."""
    global _ahead
    if _ahead is not None:
        return _ahead
    with _lock:
        if _ahead is None:
            _ahead = _load()
    return _ahead


def _load() -> dict[str, list[tuple[Callable[..., Any], tuple[Any, ...]]]]:
    if os.environ.get("POWERTRAIN_SIM_NO_AOT") == "1":
        return {}
    where = folder()
    try:
        manifest = json.loads((where / MANIFEST).read_text())
        path = where / (AOT_MODULE + EXTENSION_SUFFIXES[0])
        spec = spec_from_file_location(AOT_MODULE, path, loader=ExtensionFileLoader(AOT_MODULE, str(path)))
        if spec is None or spec.loader is None:
            return {}
        module = module_from_spec(spec)
        spec.loader.exec_module(module)
    except (OSError, ValueError, ImportError):
        return {}  # none built for this source (or unreadable): numba's JIT
    return {name: [(getattr(module, export), _freeze(args)) for export, args in entries]
            for name, entries in manifest.items()}


def build_ahead(dispatchers: dict[str, Any]) -> dict[str, Any]:
    """Build the ahead-of-time module from every version each named dispatcher has
    compiled (their types are those its callers pass); what it built, as JSON."""
    import shutil
    import tempfile
    import time

    from numba.pycc import CC

    t0 = time.perf_counter()
    where = folder()
    where.parent.mkdir(parents=True, exist_ok=True)
    manifest: dict[str, list[Any]] = {}
    with tempfile.TemporaryDirectory(dir=where.parent, prefix=".aot_build_") as tmp:
        cc = CC(AOT_MODULE)
        cc.output_dir = tmp
        cc.target_cpu = "host"  # the JIT's own target: the same instructions, the same bits
        cc.verbose = False
        n = 0
        for name, d in sorted(dispatchers.items()):
            for sig in d.nopython_signatures:
                try:
                    args = [_spec(t) for t in sig.args]
                except ValueError:
                    continue  # a version that has no check: it stays the JIT's
                export = f"k{n}"
                n += 1
                cc.export(export, sig)(d.py_func)
                manifest.setdefault(name, []).append([export, args])
        cc.compile()
        (Path(tmp) / MANIFEST).write_text(json.dumps(manifest))
        staged = Path(tmp) / "built"
        staged.mkdir()
        for f in Path(tmp).iterdir():
            if f.is_file():
                f.rename(staged / f.name)
        shutil.rmtree(where, ignore_errors=True)
        staged.rename(where)
    return {"wall_s": time.perf_counter() - t0, "exports": n, "folder": str(where)}
