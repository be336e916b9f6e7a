"""No command replaces what --out (or --plot, --fig12) names without --force; with it, the
old output is replaced, and kept if the run fails."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import pytest

from powertrain_sim import cli
from powertrain_sim.cli import _study
from powertrain_sim.fsutil import replacing

from .conftest import ROOT

DEMO = ROOT / "bags" / "startup_demo"



def _old_dir(path: Path) -> Path:
    path.mkdir()
    (path / "mine.txt").write_text("the user's")
    return path


def _old_file(path: Path) -> Path:
    path.write_text("the user's")
    return path


def _refused(capsys: pytest.CaptureFixture[str], argv: list[str], out: Path, flag: str) -> None:
    assert cli.main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"powertrain-sim: error: {flag} {out}: exists")
    assert "--force" in err[0]
    assert "the user's" in ((out / "mine.txt") if out.is_dir() else out).read_text()


def _replaced(capsys: pytest.CaptureFixture[str], argv: list[str], out: Path) -> None:
    assert cli.main([*argv, "--force"]) == 0, capsys.readouterr().err
    assert out.exists() and not (out / "mine.txt").exists()
    assert "the user's" not in (out.read_text() if out.is_file() else "")
    assert not list(out.parent.glob(f".{out.name}.replaced-*"))  # the old one is gone


# (argv with OUT for the output, the output's flag, a folder?, what a new output holds)
REAL = [
    (["analyze", str(DEMO), "--out", "OUT", "--no-png"], "--out", True, "report.html"),
    (["sweep", "--param", "K_I", "--steps", "2", "--window", "0", "0.2", "--out", "OUT"],
     "--out", True, "sweep.json"),
    (["compare", "--window", "0", "0.2", "--out", "OUT"], "--out", True, "report.html"),
    (["identify", "--starts", "1", "--out", "OUT"], "--out", False, None),
    (["uncertainty", "--samples", "2", "--window", "0", "0.2", "--workers", "1", "--out", "OUT"],
     "--out", True, "report.html"),
    (["estimate", str(DEMO), "--out", "OUT"], "--out", True, "metadata.yaml"),
    (["synth", "shutdown", "--duration", "0.2", "--out", "OUT"], "--out", True, "metadata.yaml"),
    (["sdof", "--alpha", "0.05", "--plot", "OUT"], "--plot", True, "sdof_00_up_envelope.png"),
]


@pytest.mark.parametrize("argv, flag, folder, made", REAL, ids=[r[0][0] for r in REAL])
def test_refused_then_replaced_with_force(capsys: pytest.CaptureFixture[str], tmp_path: Path,
                                          argv: list[str], flag: str, folder: bool,
                                          made: str | None) -> None:
    out = (_old_dir if folder else _old_file)(tmp_path / "out")
    argv = [str(out) if a == "OUT" else a for a in argv]
    _refused(capsys, argv, out, flag)
    _replaced(capsys, argv, out)
    if made is not None:
        assert (out / made).is_file()
    else:
        assert "K_I" in out.read_text()  # the identified YAML


def test_empty_folder_is_no_output_to_lose(capsys: pytest.CaptureFixture[str],
                                          tmp_path: Path) -> None:
    out = tmp_path / "bag"
    out.mkdir()  # the bag writer refuses any existing folder: an empty one is set aside
    assert cli.main(["synth", "startup", "--duration", "0.2", "--out", str(out)]) == 0
    assert (out / "metadata.yaml").is_file()


def _fake(monkeypatch: pytest.MonkeyPatch, name: str, fn: Callable) -> None:
    monkeypatch.setattr(_study, name, fn)  # found before the module's lazy __getattr__


def test_paper_refused_then_replaced(capsys: pytest.CaptureFixture[str], tmp_path: Path,
                                     monkeypatch: pytest.MonkeyPatch) -> None:
    def reproduce(out: Path, _progress: object) -> dict:  # the hour-long study, as files
        out.mkdir(parents=True, exist_ok=True)
        (out / "claims.md").write_text("claims\n")
        return {"runs": 0, "files": ["claims.md"]}

    _fake(monkeypatch, "reproduce", reproduce)
    out = _old_dir(tmp_path / "paper")
    _refused(capsys, ["paper", "--out", str(out)], out, "--out")
    _replaced(capsys, ["paper", "--out", str(out)], out)
    assert (out / "claims.md").read_text() == "claims\n"


def test_fig12_refused_then_replaced(capsys: pytest.CaptureFixture[str], tmp_path: Path,
                                     monkeypatch: pytest.MonkeyPatch) -> None:
    def fig12(out: Path, runs: list) -> Path:
        Path(out).mkdir(parents=True, exist_ok=True)
        (Path(out) / "fig12.png").write_bytes(b"\x89PNG")
        return Path(out) / "fig12.png"

    _fake(monkeypatch, "compare_cases", lambda progress: [])
    _fake(monkeypatch, "fig12", fig12)
    out = _old_dir(tmp_path / "f12")
    _refused(capsys, ["hbm", "--fig12", str(out)], out, "--fig12")
    _replaced(capsys, ["hbm", "--fig12", str(out), "--json"], out)
    assert json.loads(capsys.readouterr().out) == []
    assert (out / "fig12.png").is_file()


def test_failed_run_keeps_the_old_output(capsys: pytest.CaptureFixture[str], tmp_path: Path,
                                         monkeypatch: pytest.MonkeyPatch) -> None:
    def reproduce(out: Path, _progress: object) -> dict:
        out.mkdir()
        (out / "half.md").write_text("half")
        raise OSError(28, "No space left on device")

    _fake(monkeypatch, "reproduce", reproduce)
    out = _old_dir(tmp_path / "paper")
    assert cli.main(["paper", "--out", str(out), "--force"]) == 2
    assert "No space left" in capsys.readouterr().err
    assert sorted(p.name for p in out.iterdir()) == ["mine.txt"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["paper"]


def test_folder_for_a_file_and_file_for_a_folder(capsys: pytest.CaptureFixture[str],
                                                 tmp_path: Path) -> None:
    f = _old_file(tmp_path / "f")
    assert cli.main(["synth", "startup", "--out", str(f), "--force"]) == 2
    assert "is a file" in capsys.readouterr().err and f.read_text() == "the user's"


def test_replacing_unit(tmp_path: Path) -> None:
    new = tmp_path / "absent"
    with replacing(new):
        new.write_text("new")
    assert new.read_text() == "new"
    with pytest.raises(KeyboardInterrupt), replacing(new):
        new.write_text("partial")
        raise KeyboardInterrupt
    assert new.read_text() == "new"
    with replacing(new):  # a file replaced by a folder: the old one already set aside
        assert not new.exists()
        new.mkdir()
    assert new.is_dir() and [p.name for p in tmp_path.iterdir()] == ["absent"]
