"""The DDS tests' process helpers (tests/dds.py) against the output they wait on."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from . import dds


def _child(code: str, **env: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, env={**os.environ, **env})


def test_a_line_that_came_in_one_read_with_the_line_before_is_seen() -> None:
    # a node that logs an error right before 'ready' (the low-disk recording test): both
    # lines in one read sat in the text stream's buffer, where a select() on the pipe
    # never saw the second, and the node looked hung for READY_S
    proc = _child("import sys, time\nsys.stdout.write('[ERROR] x\\n[INFO] ready: y\\n')\n"
                  "sys.stdout.flush()\ntime.sleep(60)")
    try:
        assert dds.wait_for_line(proc, "ready", 20.0) == ["[ERROR] x\n", "[INFO] ready: y\n"]
    finally:
        proc.kill()
        proc.wait()


def test_a_hung_process_is_named_with_its_stacks() -> None:
    proc = _child("import time\nprint('started', flush=True)\ntime.sleep(60)",
                  PYTHONFAULTHANDLER="1")
    with pytest.raises(AssertionError, match=r"(?s)it hung.*started.*most recent call first"):
        dds.wait_for_line(proc, "ready", 1.0)
    assert proc.wait(timeout=10) != 0
