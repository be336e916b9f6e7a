"""What a bag's result depends on, as hashes: the bag's content, the configuration, the
software. A result is reused only where all three are the same (resumable runs)."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

from .. import __version__
from .._jitcache import source_digest
from ..params import DrivelineParams

#: bump when the per-bag work changes what it writes (result.json's layout, the report)
RESULT_LAYOUT = 1


def software_version() -> str:
    """The package version and the digest of its source: an edit of the code counts."""
    return f"{__version__}+src.{source_digest()[:12]}"


def param_hash(params: DrivelineParams) -> str:
    return hashlib.sha256(json.dumps(params.to_dict(), sort_keys=True).encode()).hexdigest()[:16]


def config_hash(params: DrivelineParams, settings: dict[str, Any]) -> str:
    """The parameter set and the run's settings that change a bag's result (mode)."""
    blob = json.dumps({"params": params.to_dict(), "settings": settings,
                       "layout": RESULT_LAYOUT}, sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def content_hash(path: Path, chunk: int = 1 << 20) -> str:
    """sha256 over a file, or over a folder's files (relative names and bytes, in name
    order; the .orig copies ``bag recover`` keeps left out)."""
    h = hashlib.sha256()
    files = [path] if path.is_file() else sorted(
        f for f in path.rglob("*") if f.is_file() and not f.name.endswith(".orig"))
    for f in files:
        h.update(f.relative_to(path).as_posix().encode() if f != path else f.name.encode())
        h.update(b"\0")
        with f.open("rb") as fh:
            while block := fh.read(chunk):
                h.update(block)
    return h.hexdigest()[:32]
