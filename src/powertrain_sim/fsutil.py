"""Small file-system helpers shared by the writers."""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path


def _umask() -> int:
    """The process umask, read without setting it (os.umask sets it, racing other threads)."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("Umask:"):
                return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    return 0o022


def atomic_write_text(path: Path, text: str) -> None:
    """Write a file by rename, so that a reader (or a crash) never sees half of it.

    The file gets the permissions ``open`` would give it (0666 less the umask, 0644 as a
    rule), not mkstemp's 0600: a bag's metadata.yaml must be as readable as its .mcap.
    """
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        os.fchmod(fd, 0o666 & ~_umask())
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def remove_path(path: Path) -> None:
    """Remove a file, link or directory tree; nothing if it is not there."""
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path)
    else:
        path.unlink(missing_ok=True)


@contextmanager
def replacing(path: Path) -> Iterator[None]:
    """Let the body write ``path`` anew in place of what is there.

    The old file or folder is moved aside (same folder, so a rename) and removed only once
    the body succeeds; if it fails or is interrupted, the partial new output is removed and
    the old one put back: a failed run never costs the user the previous output.
    """
    if not os.path.lexists(path):
        yield
        return
    aside = path.with_name(f".{path.name}.replaced-{os.getpid()}")
    remove_path(aside)  # left by an earlier run of this pid (a recycled id)
    os.rename(path, aside)
    try:
        yield
    except BaseException:
        remove_path(path)
        os.rename(aside, path)
        raise
    remove_path(aside)
