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
from powertrain_sim.signals.inputs import startup_trace

from .conftest import ROOT, one_error_line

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
    lb, ub = feats.nuisance_bounds()
    trace = startup_trace(rate_hz=1000.0, duration_s=2.0)  # the synthesiser's input
    start = np.interp(feats._knots, trace.t, trace.omega0) / feats._meas_fly[feats._first]
    nu = least_squares(lambda z: feats.residual(truth, z), start, bounds=(lb, ub),
                       diff_step=1e-3, max_nfev=20).x
    at_truth = _rms(feats, feats.residual(truth, nu))
    assert at_truth < 0.05
    speeds = HubFeatures(within(rec, (0.0, 0.35)))
    assert _rms(speeds, speeds.residual(truth)) > 50 * at_truth
    off = truth.replace(phi_I_d=load_params().phi_I_d)
    assert _rms(feats, feats.residual(off, nu)) > 20 * at_truth


def test_sensed_fit_recovers_three_hidden_parameters_on_a_truth_bag() -> None:
    """truth_c's phi_I_d (+20 %), K_II_c and T_D2 (-20 %) from the config's values, the bag's
    other parameters given, over 0-0.35 s (the goal's case; docs/performance.md has all
    three bags and the variants): each within 2 sigma, sigma under 5 % (each offset > 4
    sigma), the flywheel sensor's noise a part of it, the blind start's speeds reported."""
    bag = BAGS / "truth_c"
    truth = load_params(bag / "truth.yaml")
    free = ("phi_I_d", "K_II_c", "T_D2")
    base = _base(truth, free)
    sensors = bag_sensors(bag)
    assert sensors is not None
    res = fit(base, SensedFeatures(read_recording(bag), sensors, (0.0, 0.35)), free)
    assert res.observation == "sensor" and res.identifiable == list(free)
    for n in free:
        t, sd = getattr(truth, n), res.std[n]
        assert abs(res.fitted[n] - t) <= 2.0 * sd, n
        assert sd < 0.05 * t and abs(getattr(base, n) - t) > 4 * sd, n
        assert 0 < res.std_from_input[n] <= sd, n
    assert res.noise_rms < 0.1  # the pickups' noise, not the model's error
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
        zero = np.zeros((rec.stamps_ns.size, 1))
        fly = JointStateLayout.build(("flywheel",)).encode(rec.stamps_ns, zero, rec.omega0[:, None])
        hub = JointStateLayout.build((HUB_JOINT,)).encode(rec.stamps_ns, zero, rec.hub[:, None])
        with BagWriter(path, [Topic(INPUT_TOPIC, JOINT_STATE, SENSOR_DATA),
                              Topic(HUB_TOPIC, JOINT_STATE, SENSOR_DATA)], custom_data=custom) as w:
            w.write_many([INPUT_TOPIC], rec.stamps_ns, fly)
            w.write_many([HUB_TOPIC], rec.stamps_ns, hub)

    write(plain, {})
    assert bag_sensors(plain) is None
    out = tmp_path / "f.yaml"
    line = one_error_line(capsys, ["fit", str(plain), "--free", "K_I", "--observe", "sensor",
                                   "--out", str(out)])
    assert "--observe sensor" in line and "--teeth" in line
    bad = tmp_path / "bad"
    write(bad, {SENSORS_KEY: json.dumps({"flywheel": {"teeth": 60}})})
    line = one_error_line(capsys, ["fit", str(bad), "--free", "K_I", "--out", str(out)])
    assert SENSORS_KEY in line and "two tooth sensors" in line
    assert "--teeth" in one_error_line(capsys, ["fit", str(plain), "--free", "K_I", "--teeth", "0",
                                                "--out", str(out)])
    assert not out.exists()
