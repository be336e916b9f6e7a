"""Where numba keeps the compiled kernels.

numba checks a cached function against its own source file only, not against the
functions it inlined from other modules: after an edit of, say, elements/smoothing.py the
cached 4DOF kernel would silently keep the old physics. The cache therefore lives in a
folder named after a hash of the whole package source, so any change compiles anew.
Set NUMBA_CACHE_DIR yourself to override (it must be set before numba is imported).
"""

from __future__ import annotations

import functools
import hashlib
import os
from pathlib import Path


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
    if "NUMBA_CACHE_DIR" in os.environ:
        return
    base = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache"))
    os.environ["NUMBA_CACHE_DIR"] = str(base / "powertrain_sim" / "numba" / source_digest()[:16])
