"""Bad input to every command ends with one line ``powertrain-sim: error: ...`` and exit
status 2, never a traceback; a closed output pipe ends quietly (in-process unless a real
pipe is needed)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from powertrain_sim import cli, interrupt
from powertrain_sim.cli import model

from .conftest import ROOT, one_error_line

DEMO = ROOT / "bags" / "startup_demo"



@pytest.mark.parametrize("argv, words", [
    (["identify", "--starts", "0"], "--starts"),  # was an AssertionError traceback
    (["identify", "--starts", "-3"], "--starts"),
    (["identify", "--seed", "-1"], "--seed"),  # was numpy's "expected non-negative integer"
    (["sdof", "--zeta", "2"], "--zeta 2: must be < 1"),  # was "math domain error"
    (["sdof", "--eta", "0"], "--eta: eta = 0.0"),
    (["sdof", "--gamma-a", "0"], "--gamma-a: gamma_a = 0.0"),
    (["sdof", "--tp", "-1"], "--tp: Tp = -1.0"),
    (["hbm", "--th", "-1", "--omega", "1"], "--th: Th = -1.0"),
    (["sdof", "--alpha", "0"], "--alpha"),
    (["sdof", "--case", "2", "--from-config", "config/truck_4dof.yaml"], "not allowed with"),
    (["hbm", "--omega", "1", "--omega-range", "0.5", "1"], "not allowed with"),
    (["hbm", "--points", "-4", "--omega", "1"], "n_points = -4"),
    (["hbm", "--eps", "-1", "--omega", "1"], "eps_theta = -1.0"),
    (["simulate", "--rate-hz", "0"], "simulate: argument --rate-hz: must be > 0"),
    (["simulate", "--rate-hz", "nan"], "--rate-hz"),
    (["simulate", "--h-max", "-1"], "--h-max"),
    (["simulate", "--window", "1", "0"], "T0 must be below T1"),
    (["simulate", "--window", "-5", "-1"], "--window -5 -1: no samples"),
    (["simulate", "--input", "no/such.csv"], "no/such.csv: cannot read"),
    (["simulate", "--input", str(ROOT / "config")], "Is a directory"),
    (["params", "--config", str(ROOT / "config")], "Is a directory"),
    (["sweep", "--param", "K_I", "--steps", "1", "--out", "x"], "--steps 1"),
    (["sweep", "--param", "K_I", "--steps", "two", "--out", "x"], "not a whole number"),
    (["bench", "stepper", "--duration", "0"], "bench stepper: argument --duration"),
    (["bench", "stepper", "--repeats", "0"], "bench stepper: argument --repeats"),
    (["bench", "estimate", "--duration", "-1"], "--duration"),
    (["bench", "node", "--batch-period", "-1"], "--batch-period"),
    (["bench", "--estimate"], "bench"),  # the old flag: now a subcommand
    (["bench"], "required: BENCHMARK"),
    (["synth", "startup", "--out", "x", "--duration", "0"], "--duration"),
    (["synth", "startup", "--out", "x", "--rate-hz", "-1"], "--rate-hz"),
    (["estimate", str(ROOT / "config"), "--out", "x"], "not a rosbag2 bag"),
    (["estimate", "no/such", "--out", "x"], "no such bag"),
    (["estimate", str(DEMO), "--out", "x", "--output-rate-hz", "0"], "--output-rate-hz"),
    (["analyze", "no/such", "--out", "x"], "no such bag"),
    (["analyze", str(DEMO), "--out", "x", "--stft-zero-pad", "0"], "zero padding"),
    (["analyze", str(DEMO), "--out", "x", "--window", "3", "2"], "T0 must be below T1"),
    (["bag", "info", str(ROOT / "config")], "not a rosbag2 bag"),
    (["bag", "info", str(DEMO / "metadata.yaml")], "not a rosbag2 bag"),
    (["bag", "recover", str(ROOT / "config")], "no .mcap file"),
    (["replay", "x", "--rate", "0"], "--rate"),
    (["replay", "x", "--start-offset", "-1"], "--start-offset"),
    (["demo", "--rate", "-1"], "--rate"),
    (["no-such-command"], "invalid choice"),
])
def test_bad_input_one_line(capsys: pytest.CaptureFixture[str], tmp_path: Path,
                            monkeypatch: pytest.MonkeyPatch, argv: list[str], words: str) -> None:
    monkeypatch.chdir(tmp_path)  # relative outputs ("x") land here, if anything is written
    argv = [str(ROOT / a) if a == "config/truck_4dof.yaml" else a for a in argv]
    assert words in one_error_line(capsys, argv)
    assert not (tmp_path / "x").exists()


def test_identify_out_is_a_directory(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    # was "[Errno 21] Is a directory: '.d.padg1tqr.tmp' -> 'd'", after the fit
    line = one_error_line(capsys, ["identify", "--out", str(tmp_path), "--force"])
    assert f"--out {tmp_path}: is a directory" in line


def test_out_holding_the_input_or_the_working_directory(capsys: pytest.CaptureFixture[str],
                                                        tmp_path: Path,
                                                        monkeypatch: pytest.MonkeyPatch) -> None:
    # --force there would replace the input bag (or the folder we run in) by the output
    line = one_error_line(capsys, ["estimate", str(DEMO), "--out", str(DEMO), "--force"])
    assert "holds" in line and DEMO.exists()
    monkeypatch.chdir(tmp_path)
    (tmp_path / "mine.txt").write_text("keep")
    assert "working directory" in one_error_line(capsys, ["paper", "--out", ".", "--force"])
    assert (tmp_path / "mine.txt").read_text() == "keep"


def test_memory_error_one_line(capsys: pytest.CaptureFixture[str],
                               monkeypatch: pytest.MonkeyPatch) -> None:
    def huge(_args: object) -> None:
        raise MemoryError("Unable to allocate 29.8 GiB")  # as simulate --rate-hz 1e9 did

    monkeypatch.setattr(model, "cmd_params", huge)
    assert "out of memory (Unable to allocate 29.8 GiB)" in one_error_line(capsys, ["params"])


def test_interrupted_closes_and_exits_128_plus_signal(capsys: pytest.CaptureFixture[str],
                                                      monkeypatch: pytest.MonkeyPatch) -> None:
    def stopped(_args: object) -> None:
        assert signal.getsignal(signal.SIGTERM) is interrupt._handler  # installed by main
        raise interrupt.Interrupted(signal.SIGTERM)

    monkeypatch.setattr(model, "cmd_params", stopped)
    assert cli.main(["params"]) == 128 + signal.SIGTERM
    assert capsys.readouterr().err == "powertrain-sim: interrupted; files closed\n"


def test_broken_pipe_in_process(capsys: pytest.CaptureFixture[str],
                                monkeypatch: pytest.MonkeyPatch) -> None:
    def reader_gone(_args: object) -> None:
        raise BrokenPipeError(32, "Broken pipe")

    monkeypatch.setattr(model, "cmd_params", reader_gone)
    assert cli.main(["params"]) == cli.EXIT_BROKEN_PIPE
    assert capsys.readouterr().err == ""


@pytest.mark.parametrize("argv", [["params", "--json"],
                                  ["estimate", str(DEMO), "--out", "OUT", "--json"]])
def test_closed_pipe_exits_quietly(tmp_path: Path, argv: list[str]) -> None:
    """``... | head`` that has already exited: no traceback, no error line, 128 + SIGPIPE."""
    argv = [str(tmp_path / "est") if a == "OUT" else a for a in argv]
    r, w = os.pipe()
    os.close(r)  # the reader is gone before the command writes: every write gets EPIPE
    try:
        proc = subprocess.run([sys.executable, "-m", "powertrain_sim", *argv], stdout=w,
                              stderr=subprocess.PIPE, text=True, timeout=300)
    finally:
        os.close(w)
    assert proc.stderr == "" and proc.returncode == 141
