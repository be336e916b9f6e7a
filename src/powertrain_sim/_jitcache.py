"""Where numba keeps the compiled kernels, and a lighter numba import.

numba checks a cached function against its own source file only, not against the
functions it inlined from other modules: after an edit of, say, elements/smoothing.py the
cached 4DOF kernel would silently keep the old physics. The cache therefore lives in a
folder named after a hash of the whole package source, so any change compiles anew.
Set NUMBA_CACHE_DIR yourself to override (it must be set before numba is imported).

``import numba`` probes for BLAS (numba.np.arraymath: ``import scipy.linalg.cython_blas``),
which runs scipy.linalg's ``__init__`` and with it most of scipy.linalg: a third of numba's
import time here, for kernels that call no BLAS. Before that probe, the probe's own module
(the cython_blas extension) is loaded alone from scipy's folder and entered in
sys.modules, so that the probe finds it without importing its package; numba's BLAS
calls, should a kernel make any, reach the same module. Anything unexpected (no scipy,
another layout) leaves numba to import as it always does.

Loading a cached kernel, numba first "refreshes" its target context: it imports and
installs every typing and lowering registry (numba.cpython.*, numba.np.*, ~0.2-0.4 s here),
which only compiling needs; what a loaded kernel needs of it is the runtime (NRT) being
initialised. ``FunctionCache.load_overload`` is therefore wrapped to initialise the NRT and
load; a cache miss compiles as before, and numba's compiler refreshes the context itself.
"""

from __future__ import annotations

import hashlib
import os
import sys
from pathlib import Path
from typing import Any

CYTHON_BLAS = "scipy.linalg.cython_blas"


def configure() -> None:
    if not any(isinstance(f, _BlasProbeFirst) for f in sys.meta_path):
        sys.meta_path.insert(0, _BlasProbeFirst())
    if "NUMBA_CACHE_DIR" in os.environ:
        return
    pkg = Path(__file__).resolve().parent
    digest = hashlib.sha256()
    for path in sorted(pkg.rglob("*.py")):
        digest.update(path.relative_to(pkg).as_posix().encode())
        digest.update(path.read_bytes())
    base = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache"))
    os.environ["NUMBA_CACHE_DIR"] = str(base / "powertrain_sim" / "numba" / digest.hexdigest()[:16])


class _BlasProbeFirst:
    """A meta path finder for two of numba's modules: it loads cython_blas alone the moment
    numba.np.arraymath is about to be imported, and has numba.core.caching patched once it
    is loaded (for every other name it finds nothing)."""

    def find_spec(self, name: str, path: Any = None, target: Any = None) -> Any:
        if name == "numba.np.arraymath":
            load_cython_blas_alone()
        elif name == "numba.core.caching":
            from importlib.machinery import PathFinder

            spec = PathFinder.find_spec(name, path)
            if spec is not None and spec.loader is not None:
                patched: Any = _ThenPatch(spec.loader)  # a Loader by duck typing
                spec.loader = patched
            return spec
        return None


class _ThenPatch:
    """numba.core.caching's own loader, then ``load_with_runtime_only`` on the module."""

    def __init__(self, loader: Any) -> None:
        self.loader = loader

    def create_module(self, spec: Any) -> Any:
        return self.loader.create_module(spec)

    def exec_module(self, module: Any) -> None:
        self.loader.exec_module(module)
        load_with_runtime_only(module)


def load_with_runtime_only(caching: Any) -> bool:
    """Wrap ``FunctionCache.load_overload`` to initialise numba's runtime instead of
    refreshing the whole target context; False where numba's code is not the shape this
    knows (nothing changes then)."""
    cls = getattr(caching, "FunctionCache", None)
    if cls is None or not all(hasattr(cls, a) for a in
                              ("load_overload", "_load_overload",
                               "_guard_against_spurious_io_errors")):
        return False

    def load_overload(self: Any, sig: Any, target_context: Any) -> Any:
        from numba.core.runtime import rtsys

        rtsys.initialize(target_context)
        with self._guard_against_spurious_io_errors():
            return self._load_overload(sig, target_context)

    load_overload.__doc__ = cls.load_overload.__doc__
    cls.load_overload = load_overload
    return True


def load_cython_blas_alone() -> bool:
    """Enter scipy.linalg.cython_blas in sys.modules without importing scipy.linalg; False
    where it is not done (already imported, or not found: numba then imports it itself)."""
    if CYTHON_BLAS in sys.modules or "scipy.linalg" in sys.modules:
        return False
    from importlib.machinery import PathFinder
    from importlib.util import find_spec, module_from_spec

    try:
        spec = find_spec("scipy")  # a top-level spec: nothing is imported
        for name in ("scipy.linalg", CYTHON_BLAS):
            if spec is None or not spec.submodule_search_locations:
                return False
            spec = PathFinder.find_spec(name, list(spec.submodule_search_locations))
        if spec is None or spec.loader is None:
            return False
        module = module_from_spec(spec)
        sys.modules[CYTHON_BLAS] = module
        try:
            spec.loader.exec_module(module)
        except BaseException:
            del sys.modules[CYTHON_BLAS]
            raise
    except Exception:  # numba's own import of it then says what is wrong, as before
        return False
    return True
