"""fit: recovery of a hidden parameter set, identifiability, FITTED.yaml, the CLI's errors."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from powertrain_sim import cli
from powertrain_sim.fit import HubFeatures, Recording, fit
from powertrain_sim.fit.check import fit_case
from powertrain_sim.fit.solve import _hold
from powertrain_sim.fit.yamlout import fitted_yaml
from powertrain_sim.params import DrivelineParams, load_params, yaml_load
from powertrain_sim.signals.inputs import RPM
from powertrain_sim.uncertainty import load_spec

from .conftest import CONFIG, ROOT

FREE = ("K_II_c", "T_D2")
#: every torque of the model scaled together leaves the motion under a given flywheel
#: speed unchanged: inertias, stiffnesses (Kg a force per length, r fixed), damping,
#: preload, hysteresis, drag
SCALE = ("I1", "I2", "I3", "I4", "K12", "Kg", "C01", "C12", "C23", "C34", "K_I", "K_II_c",
         "K_II_d", "K_III", "Tp", "H_I", "H_II_c", "H_II_d", "T_D1", "T_D2", "T_D3")


def _csv(tmp_path: Path, rec: Recording) -> Path:
    t = (rec.stamps_ns - rec.stamps_ns[0]) * 1e-9
    rows = [f"{a:.3f},{w / RPM:.9f},{y / RPM:.9f}" for a, w, y in zip(t, rec.omega0, rec.hub,
                                                                        strict=True)]
    path = tmp_path / "run.csv"
    path.write_text("t_s,omega0_rpm,clutch_hub_rpm\n" + "\n".join(rows) + "\n")
    return path


def test_fit_recovers_a_hidden_set_within_two_sigma(params: DrivelineParams) -> None:
    """Seed 3 hides K_II_c +20 %, T_D2 -20 %; docs/performance.md has more cases (and the
    one of five where a parameter came out 2.6 sigma off)."""
    case = fit_case(params, FREE, seed=3, span_s=0.3)
    res = fit(params, HubFeatures(case.recording), FREE)
    assert res.identifiable == list(FREE) and res.not_identifiable == []
    for n in FREE:
        truth, base = getattr(case.truth, n), getattr(params, n)
        assert abs(res.fitted[n] - truth) <= 2.0 * res.std[n], n
        assert res.std[n] <= 0.05 * truth, n  # small enough to resolve the 20 % offset
        assert abs(res.fitted[n] - truth) < 0.25 * abs(base - truth), n
    assert 0.5 < res.noise_rms < 1.0  # the 0.7 rad/s of the measurement
    assert -1.0 <= res.correlation["K_II_c"]["T_D2"] <= 1.0


def test_unobservable_parameter_is_held_and_reported(params: DrivelineParams) -> None:
    """Stage II's drive travel is never reached in the first 0.3 s: no effect at all."""
    case = fit_case(params, ("T_D2",), seed=1, span_s=0.3)
    res = fit(params, HubFeatures(case.recording), ("T_D2", "phi_II_d"), starts=1)
    assert res.not_identifiable == ["phi_II_d"] and "phi_II_d" not in res.fitted
    assert res.identifiable == ["T_D2"]
    assert "no effect" in res.combinations[0].describe()


def test_drag_pair_reported_as_a_combination(params: DrivelineParams) -> None:
    """With the gears in contact the hub sees the drags reflected to the input shaft,
    T_D3 + T_D1 r_hi r_ui / (r_ho r_uo), nearly one number: the pair is reported, T_D1 held,
    T_D3 fitted given it (conditional), neither called identifiable."""
    case = fit_case(params, (), seed=3, span_s=0.3)
    res = fit(params, HubFeatures(case.recording), ("T_D1", "T_D3"), starts=1)
    (combo,) = res.combinations
    assert set(combo.parameters) == {"T_D1", "T_D3"} and combo.held == ("T_D1",)
    assert combo.describe().startswith("only T_D1 * T_D3^")
    assert res.not_identifiable == ["T_D1"] and res.conditional == ["T_D3"]
    assert res.identifiable == [] and set(res.fitted) == {"T_D3"}
    j = res.to_json()["combinations"][0]
    assert j["held"] == ["T_D1"] and j["one_sigma_relative"] > 0.2


def test_uniform_torque_scale_leaves_the_features_unchanged(params: DrivelineParams) -> None:
    """The physics behind the 'common scale' report: all torques x 1.3, same hub speed."""
    case = fit_case(params, (), seed=3, span_s=0.15)
    feats = HubFeatures(case.recording)
    scaled = params.replace(**{n: 1.3 * getattr(params, n) for n in SCALE})
    a, b = feats.residual(params), feats.residual(scaled)
    assert np.max(np.abs(a - b)) < 1e-6 * np.max(np.abs(a))
    assert np.max(np.abs(a - feats.residual(params.replace(I1=1.3 * params.I1)))) > 0.1


def test_combinations_named_from_the_jacobian() -> None:
    """The SVD test on Jacobians of known structure: a dependent pair, a common scale, a
    parameter with no effect; each held once, the rest left free."""
    rng = np.random.default_rng(0)
    a, c = rng.standard_normal(200), rng.standard_normal(200)
    names = ("Kg", "r_hi", "K_I", "I1", "T_D1")
    # Kg, r_hi enter only as Kg r_hi^2 (columns in relative units: 1 and 2 times one vector);
    # K_I and I1 only as their ratio; T_D1 not at all
    jac = np.column_stack([a, 2 * a, c, -c, np.zeros(200)])
    combos = _hold(names, list(range(5)), jac, noise=0.1, max_rel_sigma=0.1)
    text = [x.describe() for x in combos]
    assert text[0] == "T_D1 has no effect on the hub speed"
    assert "Kg * r_hi^" in " ".join(text) or "r_hi * Kg^" in " ".join(text)
    pair = next(x for x in combos if set(x.parameters) == {"Kg", "r_hi"})
    a2 = float(next(t for t in text if "r_hi" in t).split("^")[1].split(" ")[0])
    assert a2 == pytest.approx(2.0 if pair.parameters[0] == "Kg" else 0.5, rel=1e-6)
    assert sorted(h for x in combos for h in x.held)[:1] and len(combos) == 3
    # three parameters whose common scale does nothing (the columns sum to zero)
    jac2 = np.column_stack([a, c, -(a + c)])
    (scale,) = _hold(("I1", "I2", "K_I"), [0, 1, 2], jac2, 0.1, 0.1)
    assert scale.describe() == "a common scale of I1, I2, K_I leaves the hub speed unchanged" \
        or scale.describe().startswith("a common scale of ")
    assert len(scale.held) == 1


def test_fitted_yaml_round_trip(params: DrivelineParams, tmp_path: Path) -> None:
    case = fit_case(params, FREE, seed=2, span_s=0.3)
    res = fit(params, HubFeatures(case.recording), FREE, starts=1)
    text = fitted_yaml(CONFIG, res, "run_bag")
    out = tmp_path / "fitted.yaml"
    out.write_text(text)
    got = load_params(out)
    for n in FREE:
        assert getattr(got, n) == pytest.approx(res.fitted[n], rel=1e-5)
    assert got.replace(**{n: getattr(params, n) for n in FREE}) == params  # the rest as it was
    assert load_spec(out) == load_spec(CONFIG)  # the uncertainty section kept
    base_lines = CONFIG.read_text().splitlines()
    new_lines = text.splitlines()
    assert len(new_lines) == len(base_lines)
    changed = [(a, b) for a, b in zip(base_lines, new_lines, strict=True) if a != b]
    assert sorted(b.split(":")[0] for _, b in changed) == sorted(FREE)
    for _, line in changed:
        assert "# fitted from run_bag: sigma " in line and "(was " in line
    k = next(b for _, b in changed if b.startswith("K_II_c:"))
    assert "coast main springs" in k  # the base comment kept in it
    assert yaml_load(text)["uncertainty"]["input"]["ripple"] == 0.25
    # a key without a comment of its own gets one
    bare = tmp_path / "bare.yaml"
    bare.write_text("".join(line.split("#")[0].rstrip() + "\n" if line.startswith("K_II_c:")
                            else line for line in CONFIG.read_text().splitlines(True)))
    line = next(x for x in fitted_yaml(bare, res, "b2").splitlines() if x.startswith("K_II_c:"))
    assert "# fitted from b2: sigma " in line and line.endswith("(was 900)")


def test_fit_cli_json_and_yaml(params: DrivelineParams, tmp_path: Path,
                               capsys: pytest.CaptureFixture[str]) -> None:
    case = fit_case(params, FREE, seed=3, span_s=0.3)
    out = tmp_path / "fitted.yaml"
    assert cli.main(["fit", str(_csv(tmp_path, case.recording)), "--free", *FREE,
                     "--out", str(out), "--json"]) == 0
    j = json.loads(capsys.readouterr().out)
    assert set(j) >= {"fitted", "std", "correlation", "cost", "identifiable", "not_identifiable"}
    assert set(j["fitted"]) == set(FREE) == set(j["std"])
    got = load_params(out)
    assert got.K_II_c == pytest.approx(j["fitted"]["K_II_c"], rel=1e-5)
    assert "fitted from run.csv" in out.read_text()


def _one_line(capsys: pytest.CaptureFixture[str], *needles: str) -> None:
    o, err = capsys.readouterr()
    lines = err.strip().splitlines()
    assert o == "" and len(lines) == 1 and "Traceback" not in err, err
    assert lines[0].startswith("powertrain-sim: error: ")
    for s in needles:
        assert s in lines[0]


def test_fit_cli_errors(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bag = ROOT / "bags" / "startup_demo"  # a flywheel bag, no hub speed
    out = tmp_path / "f.yaml"
    assert cli.main(["fit", str(bag), "--free", "K_I", "nope", "--out", str(out)]) == 2
    _one_line(capsys, "--free", "nope")
    assert cli.main(["fit", str(bag), "--free", "mesh_damping", "--out", str(out)]) == 2
    _one_line(capsys, "mesh_damping")
    assert cli.main(["fit", str(bag), "--free", "K_I", "--out", str(out)]) == 2
    _one_line(capsys, "/clutch_hub/joint_states")
    assert not out.exists()
    truth = ROOT / "bags" / "truth_a"  # with a hub speed, 2 s
    assert cli.main(["fit", str(truth), "--free", "K_I", "--span", "5", "6", "--out",
                     str(out)]) == 2
    _one_line(capsys, "--span 5 6", "fewer than two samples")
    assert not out.exists()
    out.write_text("keep\n")
    assert cli.main(["fit", str(bag), "--free", "K_I", "--out", str(out)]) == 2
    _one_line(capsys, "--force")
    assert out.read_text() == "keep\n"


def test_features_are_noise_at_the_truth(params: DrivelineParams) -> None:
    """At the hidden set the features are the measurement noise alone (0.7 rad/s)."""
    case = fit_case(params, FREE, seed=3, span_s=0.3)
    feats = HubFeatures(case.recording)
    r = feats.residual(case.truth)
    assert r.size == feats.size == 61  # 301 samples in 5 ms windows
    assert 0.55 < float(np.sqrt(np.mean(r**2))) < 0.85
    assert float(np.sqrt(np.mean(feats.residual(params) ** 2))) > 1.5
