"""A helper process of the package fed through its stdin (the Foxglove server, the
recording): started with a pipe as large as Linux lets an unprivileged process ask for,
and written to whole."""

from __future__ import annotations

import contextlib
import fcntl
import os
import subprocess
import sys

#: the pipe to the process (Linux's default 64 KiB is ~0.1 s of everything the node says
#: at 1 kHz); 1 MiB is the most an unprivileged process may ask for
PIPE_BYTES = 1 << 20


def spawn(module: str) -> subprocess.Popen[bytes]:
    """``python -m module`` with stdin and stdout piped, stdin's pipe ``PIPE_BYTES``."""
    proc = subprocess.Popen([sys.executable, "-m", module], stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE)
    assert proc.stdin is not None
    with contextlib.suppress(OSError):  # refused: the default size
        fcntl.fcntl(proc.stdin.fileno(), fcntl.F_SETPIPE_SZ, PIPE_BYTES)
    return proc


def write_all(fd: int, data: bytes | bytearray) -> None:
    """All of ``data`` to ``fd`` (blocking); OSError as ``os.write`` raises it."""
    view = memoryview(data)
    while view:
        view = view[os.write(fd, view):]
