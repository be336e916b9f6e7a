"""Where numba keeps the compiled kernels, and a lighter numba import.

numba checks a cached function against its own source file only, not against the
functions it inlined from other modules: after an edit of, say, elements/smoothing.py the
cached 4DOF kernel would silently keep the old physics. The cache therefore lives in a
folder named after a hash of the whole package source, so any change compiles anew.
Set NUMBA_CACHE_DIR yourself to override (it must be set before numba is imported).

Inside that folder a kernel's entry is named after its module's path within the package
(``integrate``, ``elements``), not after the absolute path of the checkout or the
site-packages it was imported from (numba's own naming): the folder's hash already names
the source, and numba (0.68) checks each entry against the content of its file, so every
copy of the same source (a checkout, a wheel installed beside it, a second venv) loads the
kernels one warm-up compiled. Only in the folder ``configure`` chose: in a NUMBA_CACHE_DIR
of the user's, which may hold kernels of other versions of the source, numba's naming stays.

``import numba`` probes for BLAS (numba.np.arraymath: ``import scipy.linalg.cython_blas``),
which runs scipy.linalg's ``__init__`` and with it most of scipy.linalg: a third of numba's
import time here, for kernels that call no BLAS. Before that probe, the probe's own module
(the cython_blas extension) is loaded alone from scipy's folder and entered in
sys.modules, so that the probe finds it without importing its package; numba's BLAS
calls, should a kernel make any, reach the same module. Anything unexpected (no scipy,
another layout) leaves numba to import as it always does.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import os
import sys
from pathlib import Path
from typing import Any

CYTHON_BLAS = "scipy.linalg.cython_blas"
CACHING = "numba.core.caching"
PACKAGE = Path(__file__).resolve().parent
#: the cache folder ``configure`` chose (None where the user set NUMBA_CACHE_DIR)
_chosen_dir: str | None = None


@functools.cache
def source_digest() -> str:
    """sha256 (hex) of the package's Python source: names and contents of every module."""
    digest = hashlib.sha256()
    for path in sorted(PACKAGE.rglob("*.py")):
        digest.update(path.relative_to(PACKAGE).as_posix().encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()


def own_dir() -> str:
    """The package's own cache folder for this source (under XDG_CACHE_HOME)."""
    base = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache"))
    return os.path.abspath(base / "powertrain_sim" / "numba" / source_digest()[:16])


def configure() -> None:
    global _chosen_dir
    if not any(isinstance(f, _BlasProbeFirst) for f in sys.meta_path):
        sys.meta_path.insert(0, _BlasProbeFirst())
    ours = own_dir()
    given = os.environ.get("NUMBA_CACHE_DIR")
    if given is not None and os.path.abspath(given) != ours:
        return  # the user's (a child process inherits ours: that one is still ours)
    _chosen_dir = os.environ["NUMBA_CACHE_DIR"] = ours
    if CACHING in sys.modules:  # numba came first (imported before this package)
        register_locator(sys.modules[CACHING])


def register_locator(caching: Any) -> None:
    """Put the package-relative locator first in numba's list (``caching`` is the module
    numba.core.caching, just executed); a kernel's locator is chosen when it is decorated.
    Not where numba stamps an entry with its file's mtime (before content hashes): there a
    copy elsewhere would overwrite the checkout's entries, and the checkout the copy's."""
    if not hasattr(caching, "_hash_source_file"):
        return
    classes = caching.CacheImpl._locator_classes
    if not any(getattr(c, "powertrain_sim", False) for c in classes):
        classes.insert(0, _package_locator(caching))


def _package_locator(caching: Any) -> type:
    class PackageRelativeLocator(caching.UserProvidedCacheLocator):
        """This package's kernels in the folder ``configure`` chose, named by their path
        within the package; None (numba's next locator) for any other function."""

        powertrain_sim = True

        @classmethod
        def from_function(cls, py_func: Any, py_file: str) -> Any:
            if _chosen_dir is None or os.path.abspath(caching.config.CACHE_DIR) != _chosen_dir:
                return None
            if not Path(py_file).resolve().is_relative_to(PACKAGE):
                return None
            return super().from_function(py_func, py_file)

        @classmethod
        def get_suitable_cache_subpath(cls, py_file: str) -> str:
            rel = Path(py_file).resolve().parent.relative_to(PACKAGE)
            return "_".join(("powertrain_sim", *rel.parts))

    return PackageRelativeLocator


class _BlasProbeFirst:
    """A meta path finder: it loads cython_blas alone the moment numba.np.arraymath is
    about to be imported, and hands out numba.core.caching with the locator registered."""

    def find_spec(self, name: str, path: Any = None, target: Any = None) -> Any:
        if name == "numba.np.arraymath":
            load_cython_blas_alone()
        elif name == CACHING and _chosen_dir is not None:
            return _after_caching(name, path)
        return None


def _after_caching(name: str, path: Any) -> Any:
    """numba.core.caching's own spec, its loader wrapped so that the locator is registered
    the moment the module has run (before numba decorates anything with it)."""
    from importlib.machinery import PathFinder

    spec = PathFinder.find_spec(name, path)
    if spec is None or spec.loader is None or not hasattr(spec.loader, "exec_module"):
        return spec
    run = spec.loader.exec_module

    def exec_module(module: Any) -> None:
        run(module)
        with contextlib.suppress(Exception):  # another numba layout: numba's naming, as before
            register_locator(module)

    spec.loader.exec_module = exec_module  # type: ignore[method-assign]
    return spec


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
