from __future__ import annotations

import signal
from collections.abc import Iterator
from pathlib import Path

import pytest

from powertrain_sim import interrupt
from powertrain_sim.params import DrivelineParams, load_params

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "config" / "truck_4dof.yaml"

#: The longest test files first (wall seconds in one worker of ``make test``'s 4, measured
#: 2026-12-24): ``--dist loadfile`` hands files out in collection order, and one of these
#: started last kept one worker busy for minutes after the other three had finished.
LONG_FILES = {"test_ros.py": 190, "test_fleet.py": 150, "test_cli.py": 90,
              "test_reference.py": 70, "test_foxglove.py": 62, "test_startup.py": 60,
              "test_report.py": 50, "test_hbm.py": 49}


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    items.sort(key=lambda item: -LONG_FILES.get(item.path.name, 0))  # stable: file order kept


@pytest.fixture(scope="session")
def params() -> DrivelineParams:
    return load_params(CONFIG)


@pytest.fixture(scope="session")
def compiled(params) -> None:
    """The node's kernels compiled into the shared cache first, so that spawned nodes start
    fast (DDS tests)."""
    from powertrain_sim.ros.node import compile_kernels

    compile_kernels(params)


@pytest.fixture
def ros(compiled) -> Iterator[object]:
    """A DDS session of the test's own (tests/dds.py): its domain, context, node, executor."""
    from . import dds

    with dds.session() as d:
        yield d


@pytest.fixture(autouse=True)
def _signals() -> Iterator[None]:
    """``cli.main`` in-process installs the interrupt flag: give pytest its handlers back."""
    saved = {s: signal.getsignal(s) for s in interrupt.SIGNALS}
    yield
    interrupt.reset()
    for s, h in saved.items():
        signal.signal(s, h)


def one_error_line(capsys: pytest.CaptureFixture[str], argv: list[str]) -> str:
    """``cli.main(argv)`` in-process (or the parser's exit): status 2, nothing on stdout, one line
    ``powertrain-sim: error: ...`` on stderr and no traceback; returns that line."""
    from powertrain_sim import cli

    capsys.readouterr()
    try:
        status = cli.main(argv)
    except SystemExit as exc:  # argparse's own checks
        status = exc.code
    assert status == 2
    out, err = capsys.readouterr()
    lines = err.strip().splitlines()
    assert out == "" and len(lines) == 1, err
    assert lines[0].startswith("powertrain-sim: error: ") and "Traceback" not in err
    return lines[0]


AHEAD = ("import json; from powertrain_sim import _jit, warmup; "
         "from powertrain_sim.params import load_params; "
         "_jit.ahead() or warmup.warm_offline(load_params()); "
         "print(json.dumps(warmup.build_ahead()))")


@pytest.fixture(scope="session")
def ahead_of_time() -> Path:
    """The folder of this source's ahead-of-time kernels: ``make``'s warm-up built them;
    built here the same way where they are missing (a checkout edited since)."""
    import json
    import subprocess
    import sys

    proc = subprocess.run([sys.executable, "-c", AHEAD], capture_output=True, text=True,
                          timeout=1800)
    assert proc.returncode == 0, proc.stderr[-2000:]
    done = json.loads(proc.stdout.strip().splitlines()[-1])
    assert "error" not in done, done
    return Path(done["folder"])
