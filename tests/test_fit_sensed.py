"""fit through the speed sensors (fit/sensed.py) on the bundled truth bags: the residual at
the truth, a hidden parameter recovered, the CLI's choice of observation and its errors."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import least_squares

from powertrain_sim import cli
from powertrain_sim.bag import HUB_JOINT, HUB_TOPIC, SENSOR_DATA, BagWriter, Topic
from powertrain_sim.bag.cdr import JointStateLayout
from powertrain_sim.fit import HubFeatures, fit, read_recording
from powertrain_sim.fit.features import within
from powertrain_sim.fit.sensed import SENSORS_KEY, SensedFeatures, bag_sensors
from powertrain_sim.offline import INPUT_TOPIC
from powertrain_sim.outputs import JOINT_STATE
from powertrain_sim.params import DrivelineParams, load_params

from .conftest import ROOT, one_error_line
from .test_fit import _one_line

BAGS = ROOT / "bags"


def _rms(feats: SensedFeatures | HubFeatures, r: np.ndarray) -> float:
    count = feats._count  # r is (mean difference) * sqrt(samples) per window
    return float(np.sqrt(np.sum(r**2) / count.sum()))


def _base(truth: DrivelineParams, names: tuple[str, ...]) -> DrivelineParams:
    config = load_params()
    return truth.replace(**{n: getattr(config, n) for n in names})


def test_sensed_residual_is_the_noise_at_the_truth() -> None:
    """truth_a at its own parameters: through the sensors (the blind start's speeds fitted)
    the residual is the pickups' noise, ~0.01 rad/s; as speeds it is 100x that (the tooth
    average, the blind start); at the config's stage angle it is far above both."""
    bag = BAGS / "truth_a"
    truth = load_params(bag / "truth.yaml")
    rec = read_recording(bag)
    sensors = bag_sensors(bag)
    assert sensors is not None and sensors.flywheel.teeth == 60 and sensors.flywheel.jitter_s > 0
    feats = SensedFeatures(rec, sensors, (0.0, 0.35))
    lb, ub = feats.nuisance_bounds(truth)
    nu = least_squares(lambda z: feats.residual(truth, z), feats.nuisance_start,
                       bounds=(lb, ub), diff_step=1e-3).x
    at_truth = _rms(feats, feats.residual(truth, nu))
    assert at_truth < 0.05
    speeds = HubFeatures(within(rec, (0.0, 0.35)))
    assert _rms(speeds, speeds.residual(truth)) > 50 * at_truth
    off = truth.replace(phi_I_d=load_params().phi_I_d)
    assert _rms(feats, feats.residual(off, nu)) > 20 * at_truth


def test_sensed_fit_recovers_a_hidden_parameter_on_a_truth_bag() -> None:
    """truth_b's K_II_c (20 % below the config's) from the config's value, the bag's other
    parameters given: within 2 sigma, sigma under 5 % (the offset is > 4 sigma), the
    flywheel sensor's noise part of it; docs/performance.md has three parameters on three bags."""
    bag = BAGS / "truth_b"
    truth = load_params(bag / "truth.yaml")
    base = _base(truth, ("K_II_c",))
    sensors = bag_sensors(bag)
    assert sensors is not None
    res = fit(base, SensedFeatures(read_recording(bag), sensors, (0.0, 0.3)), ("K_II_c",))
    assert res.observation == "sensor" and res.identifiable == ["K_II_c"]
    err = res.fitted["K_II_c"] - truth.K_II_c
    assert abs(err) <= 2.0 * res.std["K_II_c"]
    assert res.std["K_II_c"] < 0.05 * truth.K_II_c
    assert abs(base.K_II_c - truth.K_II_c) > 4 * res.std["K_II_c"]
    assert 0 < res.std_from_input["K_II_c"] <= res.std["K_II_c"]
    assert set(res.nuisance) == {f"blind_start_speed_{k}ms" for k in (5, 10, 15, 20, 25)}


def test_fit_cli_chooses_the_observation(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bag = BAGS / "truth_c"
    truth = load_params(bag / "truth.yaml")
    cfg = tmp_path / "base.yaml"
    cfg.write_text((bag / "truth.yaml").read_text().replace(f"T_D2: {truth.T_D2:g}", "T_D2: 0.8"))
    assert load_params(cfg).T_D2 == 0.8
    args = ["fit", str(bag), "--free", "T_D2", "--config", str(cfg), "--span", "0", "0.25", "--json"]
    assert cli.main([*args, "--out", str(tmp_path / "s.yaml")]) == 0  # auto: the bag's sensors
    j = json.loads(capsys.readouterr().out)
    assert j["observation"] == "sensor" and set(j["std_from_flywheel_sensor"]) == {"T_D2"}
    assert abs(j["fitted"]["T_D2"] - truth.T_D2) <= 2.0 * j["std"]["T_D2"]
    assert cli.main([*args, "--observe", "speed", "--out", str(tmp_path / "v.yaml")]) == 0
    j = json.loads(capsys.readouterr().out)
    assert j["observation"] == "speed" and j["nuisance"] == {} and j["std_from_flywheel_sensor"] == {}


def test_fit_cli_sensor_errors(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    # a bag with a hub speed but no sensor record: --observe sensor needs --teeth
    src = BAGS / "truth_a"
    plain = tmp_path / "plain"
    rec = read_recording(src)
    def write(path: Path, custom: dict[str, str]) -> None:
        n = rec.stamps_ns.size
        fly = JointStateLayout.build(("flywheel",)).encode(rec.stamps_ns, np.zeros((n, 1)), rec.omega0[:, None])
        hub = JointStateLayout.build((HUB_JOINT,)).encode(rec.stamps_ns, np.zeros((n, 1)), rec.hub[:, None])
        with BagWriter(path, [Topic(INPUT_TOPIC, JOINT_STATE, SENSOR_DATA),
                              Topic(HUB_TOPIC, JOINT_STATE, SENSOR_DATA)], custom_data=custom) as w:
            w.write_many([INPUT_TOPIC], rec.stamps_ns, fly)
            w.write_many([HUB_TOPIC], rec.stamps_ns, hub)

    write(plain, {})
    assert bag_sensors(plain) is None
    out = tmp_path / "f.yaml"
    assert cli.main(["fit", str(plain), "--free", "K_I", "--observe", "sensor", "--out", str(out)]) == 2
    _one_line(capsys, "--observe sensor", "--teeth")
    bad = tmp_path / "bad"
    write(bad, {SENSORS_KEY: json.dumps({"flywheel": {"teeth": 60}})})
    assert cli.main(["fit", str(bad), "--free", "K_I", "--out", str(out)]) == 2
    _one_line(capsys, SENSORS_KEY, "two tooth sensors")
    assert "--teeth" in one_error_line(capsys, ["fit", str(plain), "--free", "K_I", "--teeth", "0",
                                                "--out", str(out)])
    assert not out.exists()
