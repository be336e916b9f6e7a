"""Identification: recovers known parameters from their own modes; the CLI writes a usable file."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from powertrain_sim.models.fourdof import modes
from powertrain_sim.params import ParamError, load_params
from powertrain_sim.study.vehicle import identify, load_targets
from powertrain_sim.study.vehicle.identify import DEFAULT_BOUNDS, ModalTargets

from .conftest import CONFIG, ROOT


def test_recovers_perturbed_parameters(params) -> None:
    free = ("I1", "I3", "K12", "K_I", "K_II_d")
    truth = params
    targets = ModalTargets(
        frequencies_hz={s: modes(truth, s).frequencies_hz for s in ("I", "II_d")},
        shapes={s: modes(truth, s).shapes for s in ("I", "II_d")},
        free=free, bounds=DEFAULT_BOUNDS,
    )
    start = truth.replace(I1=truth.I1 * 1.4, I3=truth.I3 * 0.7, K12=truth.K12 * 1.3,
                          K_I=truth.K_I * 0.6, K_II_d=truth.K_II_d * 1.5)
    res = identify(start, targets, starts=3)
    assert res.max_frequency_error < 1e-4
    for k in free:
        assert getattr(res.params, k) == pytest.approx(getattr(truth, k), rel=0.01), k


def test_table1_identification_meets_the_bar(params) -> None:
    res = identify(params, load_targets(ROOT / "config" / "table1_targets.yaml"), starts=2)
    assert res.max_frequency_error < 0.01 and res.max_shape_error < 0.1


def test_targets_errors(tmp_path: Path) -> None:
    bad = tmp_path / "t.yaml"
    cases = [
        ({"stages": {"IV": {"frequencies_hz": [1]}}, "free": ["I1"]}, "unknown stage"),
        ({"stages": {"I": {"frequencies_hz": [-1]}}, "free": ["I1"]}, "positive"),
        ({"stages": {"I": {"frequencies_hz": [12]}}, "free": ["zz"]}, "free"),
        ({"stages": {"I": {"frequencies_hz": [12]}}, "free": ["b"]}, "no bounds"),
    ]
    for data, words in cases:
        bad.write_text(yaml.safe_dump(data))
        with pytest.raises(ParamError, match=words):
            load_targets(bad)


def test_cli_writes_loadable_yaml_with_comments(tmp_path: Path) -> None:
    targets = tmp_path / "my_vehicle.yaml"
    targets.write_text(yaml.safe_dump({"stages": {"I": {"frequencies_hz": [11.0, 430.0]}},
                                       "free": ["K_I", "I1"]}))
    out = tmp_path / "out.yaml"
    proc = subprocess.run([sys.executable, "-m", "powertrain_sim", "identify", "--targets",
                           str(targets), "--out", str(out), "--starts", "2", "--json"],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    report = json.loads(proc.stdout)
    assert report["max_frequency_error"] < 1e-3
    fitted = load_params(out)
    np.testing.assert_allclose(modes(fitted, "I").frequencies_hz[:2], [11.0, 430.0], rtol=1e-3)
    assert "[T1]" in out.read_text() and "[E]" in out.read_text()  # comments kept
    assert fitted.K12 == load_params(CONFIG).K12  # not free: untouched
