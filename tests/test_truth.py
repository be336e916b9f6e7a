"""Truth bags, residuals and validate (issue 14 §1-2)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from powertrain_sim.cli import main
from powertrain_sim.offline import estimate_bag
from powertrain_sim.outputs import read_residuals
from powertrain_sim.params import load_params
from powertrain_sim.report.validate import validate
from powertrain_sim.resources import TRUTH_BAGS, bundled_bag
from powertrain_sim.sensors import ToothSensor
from powertrain_sim.signals.residuals import ResidualTracker
from powertrain_sim.truth import read_truth, synth_vehicle_bag

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "config" / "truck_4dof.yaml"
TRUTH = bundled_bag("truth_a") / "truth.yaml"


# --- the residual tracker -------------------------------------------------------------------
def test_residuals_interpolate_in_any_arrival_order() -> None:
    ns = np.arange(0, 10_000_000, 1_000_000, dtype=np.int64)  # estimates every 1 ms
    est = 100.0 + 0.5 * np.arange(ns.size)  # a ramp: linear interpolation is exact
    meas_ns = ns[1:-1] + 500_000  # between frames
    meas = 100.0 + 0.5 * (np.arange(1, ns.size - 1) + 0.5) + 0.25  # offset 0.25 rad/s

    a = ResidualTracker(window_s=0.004)
    first = a.add_estimates(ns, est)
    got = a.add_measured(meas_ns, meas)
    assert first.size == 0 and got.size == meas_ns.size
    b = ResidualTracker(window_s=0.004)
    pend = b.add_measured(meas_ns, meas)  # measured first: held until the estimate covers them
    assert pend.size == 0
    parts = [b.add_estimates(ns[i:i + 3], est[i:i + 3]) for i in range(0, ns.size, 3)]
    stamps = np.concatenate([p.stamps_ns for p in parts])
    np.testing.assert_array_equal(stamps, got.stamps_ns)
    np.testing.assert_allclose(got.residual, 0.25, atol=1e-12)
    np.testing.assert_allclose(np.concatenate([p.residual for p in parts]), 0.25, atol=1e-12)
    np.testing.assert_allclose(got.rms, 0.25, atol=1e-12)  # rms of a constant


def test_residual_window_rms() -> None:
    tr = ResidualTracker(window_s=0.002)  # 2 ms: the last 2 samples at 1 kHz
    ns = np.arange(6, dtype=np.int64) * 1_000_000
    tr.add_estimates(ns, np.zeros(6))
    r = tr.add_measured(ns, np.array([0.0, 3.0, 4.0, 0.0, 0.0, 0.0]))
    np.testing.assert_allclose(r.rms, [0.0, np.sqrt(4.5), np.sqrt(12.5), np.sqrt(8.0), 0.0, 0.0])
    late = tr.add_measured(np.array([-5_000_000], np.int64), np.array([1.0]))
    assert late.size == 0 and tr.late == 1  # older than every estimate: counted


def test_a_long_block_keeps_what_one_sample_at_a_time_keeps() -> None:
    """A block of 3 s at 1 kHz (offline) enters only the estimates the 1 s cut keeps: the
    kept estimates, the late count and every residual are those of one-sample pushes,
    for measured samples before, inside and after the kept span."""
    rng = np.random.default_rng(3)
    ns = np.arange(3000, dtype=np.int64) * 1_000_000
    est = 100.0 + rng.standard_normal(ns.size)
    meas_ns = np.array([10_000_000, 1_999_500_000, 2_500_250_000, 2_999_000_000, 3_500_000_000])
    meas = np.array([1.0, 2.0, 3.0, 4.0, 5.0])
    long_, single = ResidualTracker(window_s=0.01), ResidualTracker(window_s=0.01)
    for tr in (long_, single):
        tr.add_measured(meas_ns[-1:], meas[-1:])  # pending beyond the estimates
    got_long = [long_.add_estimates(ns, est)]
    got_single = [single.add_estimates(ns[i:i + 1], est[i:i + 1]) for i in range(ns.size)]
    got_long.append(long_.add_measured(meas_ns[:-1], meas[:-1]))
    got_single.append(single.add_measured(meas_ns[:-1], meas[:-1]))
    assert list(long_._est) == list(single._est) and len(long_._est) == 1001
    assert long_.late == single.late == 1  # the one before the kept second
    for field in ("stamps_ns", "residual", "rms"):
        np.testing.assert_array_equal(*(np.concatenate([getattr(r, field) for r in rs])
                                        for rs in (got_long, got_single)))


# --- synth vehicle: error paths -------------------------------------------------------------
def test_synth_vehicle_errors(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "bag"
    assert main(["synth", "vehicle", "--out", str(out)]) == 2
    assert "--truth TRUTH.yaml is required" in capsys.readouterr().err
    assert main(["synth", "vehicle", "--truth", str(tmp_path / "nope.yaml"), "--out", str(out)]) == 2
    assert "no such file" in capsys.readouterr().err
    bad = tmp_path / "bad.yaml"
    bad.write_text("I1: [1, 2\n")
    assert main(["synth", "vehicle", "--truth", str(bad), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "bad.yaml" in err
    bad.write_text(CONFIG.read_text().replace("K_II_c: 900.0", "K_II_c: -1"))
    assert main(["synth", "vehicle", "--truth", str(bad), "--out", str(out)]) == 2
    assert "K_II_c" in capsys.readouterr().err
    out.mkdir()
    (out / "keep").write_text("mine")
    assert main(["synth", "vehicle", "--truth", str(TRUTH), "--out", str(out)]) == 2
    assert "--force replaces it" in capsys.readouterr().err
    assert (out / "keep").read_text() == "mine"
    assert main(["synth", "startup", "--truth", str(TRUTH), "--out", str(tmp_path / "x")]) == 2
    assert "is for synth vehicle" in capsys.readouterr().err
    assert not out.joinpath("metadata.yaml").exists()


# --- a truth bag seen through a fine sensor -------------------------------------------------
@pytest.fixture(scope="module")
def fine_bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """1 s of the truth_a truth through 2000-tooth sensors without jitter: the sensor's
    effect is small, so the residual of the truth config is too."""
    out = tmp_path_factory.mktemp("truth") / "fine"
    synth_vehicle_bag(load_params(TRUTH), out, ToothSensor(2000), duration_s=1.0)
    return out


def test_residual_small_with_the_truth_config_large_with_a_wrong_one(fine_bag: Path,
                                                                     tmp_path: Path) -> None:
    right = estimate_bag(fine_bag, tmp_path / "right", load_params(TRUTH)).summary["hub"]
    wrong = estimate_bag(fine_bag, tmp_path / "wrong", load_params(CONFIG).replace(
        K_I=2 * load_params(CONFIG).K_I)).summary["hub"]
    assert right["residuals"] == 1001 and right["no_residual"] == 0
    # measured 1.36 rad/s (the open-loop start-up from rest is sensitive to the sensor's
    # first tooth periods, docs/model.md) against 10.7 with the wrong config
    assert right["residual_rms_rad_s"] < 2.0
    assert wrong["residual_rms_rad_s"] > 5 * right["residual_rms_rad_s"]
    res = read_residuals(tmp_path / "right")
    assert res is not None and res.size == 1001


def test_validate_table2_equals_the_truth(fine_bag: Path) -> None:
    v = validate(fine_bag, load_params(TRUTH))
    meas, truth = v.tables["measured"], v.tables["truth"]
    for k in ("theta01_dot_max_rpm", "theta01_dot_min_rpm", "theta01_dot_pp_rpm"):
        assert meas[k] == pytest.approx(truth[k], rel=0.01, abs=1.0)
    assert meas["t_max_s"] == pytest.approx(truth["t_max_s"], abs=0.002)
    fr = read_truth(fine_bag).frames
    assert fr.shape[0] == 1001


def test_bundled_truth_bags() -> None:
    for name in TRUTH_BAGS:
        bag = bundled_bag(name)
        assert sum(f.stat().st_size for f in bag.iterdir()) < 2**20
        assert (bag / "truth.yaml").is_file()
        load_params(bag / "truth.yaml")


def test_synth_vehicle_cli_and_validate_cli(tmp_path: Path, fine_bag: Path,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    import json

    from powertrain_sim.bag import read_hub

    out = tmp_path / "short"
    assert main(["synth", "vehicle", "--truth", str(TRUTH), "--out", str(out), "--duration", "0.3",
                 "--teeth", "30", "--noise", "0", "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["samples"] == 301 and s["sensors"]["flywheel"]["teeth"] == 30
    hub = read_hub(out)
    assert hub is not None and hub.stamps_ns.size == 301
    assert main(["synth", "vehicle", "--truth", str(TRUTH), "--out", str(out), "--duration", "0.3"]) == 2
    capsys.readouterr()

    assert main(["validate", str(bundled_bag("startup_demo")), "--out", str(tmp_path / "v0")]) == 2
    assert "no measured clutch-hub speed" in capsys.readouterr().err
    report = tmp_path / "v"
    assert main(["validate", str(fine_bag), "--out", str(report), "--config", str(TRUTH),
                 "--json"]) == 0
    j = json.loads(capsys.readouterr().out)
    assert set(j["table2"]) == {"measured", "model", "truth"}
    assert j["residual"]["samples"] == 1001
    for name in ("report.html", "validate.json", "residual.png", "orders.png"):
        assert (report / name).is_file(), name
    assert main(["validate", str(fine_bag), "--out", str(report)]) == 2  # exists: --force
    assert "--force" in capsys.readouterr().err
