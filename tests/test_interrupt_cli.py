"""Ctrl-C as a terminal sends it (SIGINT to the command's whole process group) ends `paper`
and `sweep` promptly: exit 130, one line, no traceback, no process left; and the progress
bar is drawn on a terminal only."""

from __future__ import annotations

import os
import pty
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import pytest

from powertrain_sim import interrupt

LIMIT_S = 10.0  # generous: the stop is measured at about a second (docs/performance.md)


def _group(pgid: int) -> list[int]:
    """The live (not zombie) processes of a process group."""
    out = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            stat = (d / "stat").read_text()
        except OSError:
            continue
        fields = stat.rsplit(")", 1)[1].split()
        if int(fields[2]) == pgid and fields[0] != "Z":
            out.append(int(d.name))
    return out


def _start(*args: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "powertrain_sim", *args],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)  # its own group, as a shell job has


def _wait_for(proc: subprocess.Popen, ready: Callable[[], bool], timeout: float = 600) -> None:
    end = time.monotonic() + timeout
    while not ready():
        assert proc.poll() is None, proc.communicate()[1]
        assert time.monotonic() < end, "the command never reached the point to interrupt"
        time.sleep(0.05)


def _ctrl_c(proc: subprocess.Popen) -> tuple[float, str]:
    """SIGINT to the group; (seconds until the command exited, its stderr)."""
    t0 = time.monotonic()
    os.killpg(proc.pid, signal.SIGINT)
    try:
        _, err = proc.communicate(timeout=60)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate()
        raise
    elapsed = time.monotonic() - t0
    print(f"stopped {elapsed:.2f} s after SIGINT")  # the figure docs/performance.md quotes
    return elapsed, err


def _check_stopped(proc: subprocess.Popen, elapsed: float, err: str) -> None:
    assert proc.returncode == 130, err
    assert "Traceback" not in err and "KeyboardInterrupt" not in err, err
    assert err.strip().splitlines()[-1] == "powertrain-sim: interrupted; files closed"
    assert elapsed < LIMIT_S
    time.sleep(0.2)
    assert _group(proc.pid) == []  # the workers went with it


def _has_workers(proc: subprocess.Popen) -> Callable[[], bool]:
    return lambda: len(_group(proc.pid)) > 1


def test_paper_stops_in_its_pool(tmp_path: Path) -> None:
    proc = _start("paper", "--out", str(tmp_path / "p"))
    _wait_for(proc, _has_workers(proc))
    time.sleep(0.5)  # the workers are at their sweeps
    _check_stopped(proc, *_ctrl_c(proc))


def test_paper_stops_in_its_serial_part(tmp_path: Path) -> None:
    """After the grid (table.csv written) come the spectra and figures in the main process:
    they stop at once too (they used to run on for 25-30 s)."""
    out = tmp_path / "p"
    proc = _start("paper", "--out", str(out))
    _wait_for(proc, lambda: (out / "table.csv").exists())
    time.sleep(0.5)
    _check_stopped(proc, *_ctrl_c(proc))


def test_sweep_stops(tmp_path: Path) -> None:
    # enough cases that it cannot finish before the signal, however quiet the machine
    proc = _start("sweep", "--param", "K_I", "--steps", "81", "--out", str(tmp_path / "s"))
    _wait_for(proc, _has_workers(proc))
    time.sleep(0.5)
    _check_stopped(proc, *_ctrl_c(proc))
    assert not (tmp_path / "s" / "sweep.json").exists()


def test_immediate_raises_in_a_busy_loop() -> None:
    """interrupt.immediate: a signal raises Interrupted where the main thread is, not at
    the next check."""
    interrupt.reset()
    interrupt.install()
    with pytest.raises(interrupt.Interrupted), interrupt.immediate():
        os.kill(os.getpid(), signal.SIGINT)
        for _ in range(10**9):  # never reaches a check
            pass
    assert interrupt.requested()


def test_progress_bar_on_a_terminal_only(tmp_path: Path) -> None:
    """A tqdm bar on stderr when it is a terminal, counting to 100 % at the end; nothing on
    stderr when it is a pipe."""
    args = ["sweep", "--param", "K_I", "--steps", "2", "--window", "0", "0.2"]
    master, slave = pty.openpty()
    proc = subprocess.Popen([sys.executable, "-m", "powertrain_sim", *args, "--out",
                             str(tmp_path / "tty")], stdout=subprocess.PIPE, stderr=slave)
    os.close(slave)
    chunks = []
    while True:
        try:
            data = os.read(master, 4096)
        except OSError:  # the other end closed
            break
        if not data:
            break
        chunks.append(data)
    proc.wait(600)
    os.close(master)
    tty = b"".join(chunks).decode(errors="replace")
    assert proc.returncode == 0
    assert "sweep" in tty and "100%" in tty and "\r" in tty
    piped = subprocess.run([sys.executable, "-m", "powertrain_sim", *args, "--out",
                            str(tmp_path / "pipe")], capture_output=True, text=True, timeout=600)
    assert piped.returncode == 0 and piped.stderr == ""
