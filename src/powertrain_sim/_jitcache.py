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
"""

from __future__ import annotations

import functools
import hashlib
import os
import sys
from pathlib import Path
from typing import Any

CYTHON_BLAS = "scipy.linalg.cython_blas"


@functools.cache
def source_digest() -> str:
    """sha256 (hex) of the package's Python source: names and contents of every module."""
    pkg = Path(__file__).resolve().parent
    digest = hashlib.sha256()
    for path in sorted(pkg.rglob("*.py")):
        digest.update(path.relative_to(pkg).as_posix().encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()


def configure() -> None:
    if not any(isinstance(f, _BlasProbeFirst) for f in sys.meta_path):
        sys.meta_path.insert(0, _BlasProbeFirst())
    if "NUMBA_CACHE_DIR" in os.environ:
        return
    base = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache"))
    os.environ["NUMBA_CACHE_DIR"] = str(base / "powertrain_sim" / "numba" / source_digest()[:16])


class _BlasProbeFirst:
    """A meta path finder that finds nothing: it loads cython_blas alone the moment
    numba.np.arraymath is about to be imported."""

    def find_spec(self, name: str, path: Any = None, target: Any = None) -> None:
        if name == "numba.np.arraymath":
            load_cython_blas_alone()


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
