"""uncertainty: the YAML section, Monte Carlo bands (ordered, seeded, zero width at zero sigma)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from powertrain_sim import cli
from powertrain_sim.params import ParamError, load_params
from powertrain_sim.signals import load_trace, startup_trace
from powertrain_sim.uncertainty import load_spec, run_monte_carlo
from powertrain_sim.uncertainty.spec import UncertaintySpec

from .conftest import CONFIG

WINDOW = (0.0, 0.6)  # the first clutch resonance: short cases


def _config(tmp_path: Path, section: str) -> Path:
    text = CONFIG.read_text()
    base = text[:text.index("uncertainty:")]
    path = tmp_path / "c.yaml"
    path.write_text(base + section)
    return path


def test_bundled_section_loads() -> None:
    spec = load_spec(CONFIG)
    assert spec.parameters["C01"] == 0.5 and spec.input == {"ripple": 0.25, "crank_speed": 0.1}
    assert load_params(CONFIG).C01 == 0.05  # the section is not a parameter


def test_bands_ordered_and_seeded() -> None:
    p = load_params(CONFIG)
    spec = load_spec(CONFIG)
    tr = startup_trace(duration_s=WINDOW[1])
    a = run_monte_carlo(p, spec, "startup", tr, WINDOW, samples=6, seed=7, workers=1)
    b = run_monte_carlo(p, spec, "startup", tr, WINDOW, samples=6, seed=7, workers=2)
    assert a.to_json() == b.to_json()  # the draws do not depend on the workers
    c = run_monte_carlo(p, spec, "startup", tr, WINDOW, samples=6, seed=8, workers=2)
    assert c.to_json()["bands"] != a.to_json()["bands"]
    for band in a.to_json()["bands"].values():
        assert band["p05"] <= band["p50"] <= band["p95"]
    env = a.envelope_band()
    assert np.all(env[0] <= env[1]) and np.all(env[1] <= env[2])
    pp = a.to_json()["bands"]["theta01_dot_pp_rpm"]
    assert pp["p95"] - pp["p05"] > 10.0  # the parameters and input do move it


def test_zero_sigma_gives_zero_width(tmp_path: Path) -> None:
    cfg = _config(tmp_path, "uncertainty:\n  parameters:\n    C01: 0\n    Tp: 0.0\n"
                  "  input:\n    ripple: 0\n    crank_speed: 0\n")
    p, spec = load_params(cfg), load_spec(cfg)
    res = run_monte_carlo(p, spec, "startup", startup_trace(duration_s=WINDOW[1]), WINDOW,
                          samples=3, seed=1, workers=1)
    for band in res.to_json()["bands"].values():
        assert band["p05"] == band["p50"] == band["p95"]
    env = res.envelope_band()
    assert np.array_equal(env[0], env[2]) and res.varied == []


def test_spec_errors(tmp_path: Path) -> None:
    with pytest.raises(ParamError, match="unknown parameter 'nope'"):
        load_spec(_config(tmp_path, "uncertainty:\n  parameters:\n    nope: 0.1\n"))
    with pytest.raises(ParamError, match=r"uncertainty\.parameters\.C01"):
        load_spec(_config(tmp_path, "uncertainty:\n  parameters:\n    C01: -1\n"))
    with pytest.raises(ParamError, match="unknown key 'speed'"):
        load_spec(_config(tmp_path, "uncertainty:\n  input:\n    speed: 0.1\n"))
    assert load_spec(_config(tmp_path, "")) == UncertaintySpec()


def test_cli_json_and_report(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "bands"
    argv = ["uncertainty", "--samples", "4", "--window", "0", "0.6", "--workers", "2",
            "--seed", "3", "--json", "--out", str(out)]
    assert cli.main(argv) == 0
    j = json.loads(capsys.readouterr().out)
    assert j["samples"] == 4 and "input.crank_speed" in j["varied"]
    assert set(j["bands"]) >= {"theta01_dot_max_rpm", "t_max_s", "rattle_23_pct"}
    assert (out / "report.html").read_text().count("<img") == 1
    assert (out / "bands.png").stat().st_size > 1000
    assert cli.main(argv) == 2  # exists: --force needed
    assert "--force" in capsys.readouterr().err
    bad = _config(tmp_path, "uncertainty:\n  parameters:\n    nope: 0.1\n")
    assert cli.main(["uncertainty", "--samples", "2", "--config", str(bad)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "nope" in err[0]


def test_a_measured_input_is_taken_as_it_is(tmp_path: Path) -> None:
    """A CSV input: only the parameters vary (input_varied false, no input.* sigma)."""
    tr = startup_trace(duration_s=WINDOW[1])
    csv = tmp_path / "in.csv"
    csv.write_text("t_s,omega0_rad_s\n" + "".join(f"{t:.3f},{w:.9f}\n"
                                                 for t, w in zip(tr.t, tr.omega0, strict=True)))
    cfg = _config(tmp_path, "uncertainty:\n  parameters:\n    C01: 0\n"
                  "  input:\n    ripple: 0.5\n    crank_speed: 0.5\n")
    res = run_monte_carlo(load_params(cfg), load_spec(cfg), str(csv), load_trace(csv), WINDOW,
                          samples=2, seed=0, workers=1)
    assert not res.input_varied and res.varied == [] and "input.ripple" not in res.sigma
    for band in res.to_json()["bands"].values():
        assert band["p05"] == band["p95"]
