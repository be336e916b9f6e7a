from __future__ import annotations

import signal
from collections.abc import Iterator
from pathlib import Path

import pytest

from powertrain_sim import interrupt
from powertrain_sim.params import DrivelineParams, load_params

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "config" / "truck_4dof.yaml"


@pytest.fixture(scope="session")
def params() -> DrivelineParams:
    return load_params(CONFIG)


@pytest.fixture(autouse=True)
def _signals() -> Iterator[None]:
    """``cli.main`` in-process installs the interrupt flag: give pytest its handlers back."""
    saved = {s: signal.getsignal(s) for s in interrupt.SIGNALS}
    yield
    interrupt.reset()
    for s, h in saved.items():
        signal.signal(s, h)
