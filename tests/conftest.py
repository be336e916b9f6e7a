from __future__ import annotations

from pathlib import Path

import pytest

from powertrain_sim.params import DrivelineParams, load_params

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "config" / "truck_4dof.yaml"


@pytest.fixture(scope="session")
def params() -> DrivelineParams:
    return load_params(CONFIG)
