"""The state observer (issue 14 section 3) on in-memory truth cases: against open loop, its
2-sigma band, determinism, convergence with the truth's parameters, and `estimate --mode`."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from powertrain_sim import cli
from powertrain_sim.bench.observer import case_errors
from powertrain_sim.estimator import Estimator
from powertrain_sim.models import frame as F
from powertrain_sim.observe import Observer, ObserverConfig
from powertrain_sim.observe.truth import truth_case, truth_params
from powertrain_sim.offline import hub_at_stamps
from powertrain_sim.outputs import read_driveline
from powertrain_sim.params import load_params
from powertrain_sim.signals.inputs import RPM

from .conftest import ROOT

NOMINAL = load_params()
DURATION = 1.0  # s: the start-up through the clutch resonance (dtheta01 peaks at ~0.47 s)


@pytest.fixture(scope="module")
def case():  # type: ignore[no-untyped-def]
    return truth_case(NOMINAL, seed=1, duration_s=DURATION)


@pytest.fixture(scope="module", params=["substep_end", "located"])
def events(request) -> str:  # type: ignore[no-untyped-def]
    """Both ways of the members' switches meet the goals (the default: "substep_end")."""
    return str(request.param)


@pytest.fixture(scope="module")
def observed(case, events):  # type: ignore[no-untyped-def]
    cfg = ObserverConfig(seed=1, member_events=events)
    return Observer(NOMINAL, cfg).push(case.trace.t, case.trace.omega0, case.hub)


def test_truth_hides_parameters_20_percent_off(case) -> None:  # type: ignore[no-untyped-def]
    for name in ("phi_I_d", "K_II_c", "Tp", "H_II_d", "C01", "T_D2"):
        assert abs(getattr(case.params, name) / getattr(NOMINAL, name) - 1.0) == pytest.approx(0.2)
    assert truth_params(NOMINAL, 1) == case.params and truth_params(NOMINAL, 2) != case.params
    noise = case.hub - case.frames[:, F.OMEGA1]
    assert 0.6 < float(np.std(noise)) < 0.8  # the stated 0.7 rad/s rms


def test_observer_at_most_a_third_of_open_loop(case, observed) -> None:  # type: ignore[no-untyped-def]
    ol = Estimator(NOMINAL).push(case.trace.t, case.trace.omega0).frames
    e_ol = case_errors(case, ol, None)
    e_ob = case_errors(case, observed.frames, observed.std)
    assert e_ol["dtheta01_rms"] > 3.0  # the 20 % errors matter (rad/s)
    assert e_ob["dtheta01_rms"] <= 0.25 * e_ol["dtheta01_rms"]  # goal 1/3, with margin
    assert e_ob["dtheta01_rms"] < 0.7  # below the sensor's own noise
    assert e_ob["theta01_rms"] < e_ol["theta01_rms"]


def test_theta01_within_two_sigma(case, observed) -> None:  # type: ignore[no-untyped-def]
    e = case_errors(case, observed.frames, observed.std)
    assert e["theta01_in_2sigma"] >= 0.9
    sd = observed.std[1:, F.THETA01]
    assert np.all(sd > 0) and np.median(sd) < 0.05  # a band, and not a vacuous one (rad)
    assert observed.std.shape == observed.frames.shape
    assert np.all(observed.std[:, [F.T, F.THETA0, F.OMEGA0]] == 0)  # the input is known


def test_deterministic_with_seed_and_block_split(case, observed, events) -> None:  # type: ignore[no-untyped-def]
    t, w, y = case.trace.t[:400], case.trace.omega0[:400], case.hub[:400]
    ob = Observer(NOMINAL, ObserverConfig(seed=1, member_events=events))
    parts = [ob.push(t[a:b], w[a:b], y[a:b]) for a, b in ((0, 1), (1, 137), (137, 138), (138, 400))]
    np.testing.assert_array_equal(np.concatenate([p.frames for p in parts]), observed.frames[:400])
    np.testing.assert_array_equal(np.concatenate([p.std for p in parts]), observed.std[:400])
    other = Observer(NOMINAL, ObserverConfig(seed=2, member_events=events)).push(
        t, w, y)
    assert not np.array_equal(other.frames, observed.frames[:400])


def test_one_sample_pushes_through_gate_holds_equal_the_batch(case) -> None:  # type: ignore[no-untyped-def]
    """The node's path (one sample a call: the gate passes most as they come, holds the
    samples after a jump and an outlier) gives the batch's frames, sigmas and counts."""
    n = 120
    t, w, y = case.trace.t[:n].copy(), case.trace.omega0[:n], case.hub[:n].copy()
    t[60:] += 2.0  # a forward jump: held, then confirmed as the new timeline
    t[30] += 1.0  # a lone far-future outlier: held, then discarded
    y[40:45] = np.nan  # no hub measurement there
    batch_ob = Observer(NOMINAL, ObserverConfig(seed=3))
    batch = batch_ob.push(t, w, y)
    live_ob = Observer(NOMINAL, ObserverConfig(seed=3))
    parts = [live_ob.push(t[k], w[k], y[k]) for k in range(n)]
    np.testing.assert_array_equal(np.concatenate([p.frames for p in parts]), batch.frames)
    np.testing.assert_array_equal(np.concatenate([p.std for p in parts]), batch.std)
    assert live_ob.counts == batch_ob.counts
    assert batch_ob.counts.gaps == 1 and batch.frames.shape[0] == n - 1  # the outlier's row is not there


def test_zero_process_noise_truth_params_tracks_truth(case) -> None:  # type: ignore[no-untyped-def]
    """The truth's own model (its parameters, switches located as the truth's): with no
    process noise the filter tracks it. The default members' switches at the substep's end
    are a model error that only the process noise covers (4.4 rad/s rms here without it)."""
    cfg = ObserverConfig(q_drift=0.0, q_torque=0.0, q_theta01=0.0, init_torque=0.0,
                         member_events="located")
    block = Observer(case.params, cfg).push(case.trace.t, case.trace.omega0, case.hub)
    err = F.dtheta01(block.frames) - F.dtheta01(case.frames)
    late = block.frames[:, F.T] > 0.1  # after the initial spread (10 mrad in theta01) is resolved
    assert np.sqrt(np.mean(err[late] ** 2)) < 0.15  # rad/s: 1/5 of the sensor's noise (0.07)
    e01 = np.abs(block.frames[late, F.THETA01] - case.frames[late, F.THETA01])
    assert np.sqrt(np.mean(e01**2)) < 1e-3 and e01.max() < 5e-3  # rad (0.4 and 2 mrad)
    sd = block.std[late, F.THETA01]
    assert np.median(sd) < 1e-3 and np.mean(e01 <= 2 * sd) >= 0.9  # it knows it


def test_no_hub_measurement_is_prediction_only(case, events: str) -> None:  # type: ignore[no-untyped-def]
    """Zero spread, nothing to fuse: the open loop ("located": the same kernel; "substep_end":
    its switches up to a substep late, a first-order error)."""
    cfg = ObserverConfig(q_drift=0.0, q_torque=0.0, q_theta01=0.0, init_theta01=0.0,
                         init_torque=0.0, member_events=events)
    t, w = case.trace.t, case.trace.omega0
    block = Observer(NOMINAL, cfg).push(t, w, np.nan)
    n = 300
    hub = np.full(n, np.inf)
    hub[::2] = np.nan
    np.testing.assert_array_equal(Observer(NOMINAL, cfg).push(t[:n], w[:n], hub).frames,
                                  block.frames[:n])
    ol = Estimator(NOMINAL).push(t, w).frames
    cols = slice(F.THETA01, F.OMEGA4 + 1)
    if events == "located":
        np.testing.assert_allclose(block.frames[:n, cols], ol[:n, cols], rtol=0, atol=1e-9)
    else:  # 4 % rms on this start-up (measured: 3.9 %), not the same
        d, ref = F.dtheta01(block.frames) - F.dtheta01(ol), F.dtheta01(ol)
        assert 1e-4 < np.sqrt(np.mean(d**2) / np.mean(ref**2)) < 0.06


def test_config_checked() -> None:
    with pytest.raises(ValueError, match="members"):
        ObserverConfig(members=1)
    with pytest.raises(ValueError, match="hub_noise"):
        ObserverConfig(hub_noise=0.0)
    with pytest.raises(ValueError, match="q_theta01"):
        ObserverConfig(q_theta01=-1.0)
    with pytest.raises(ValueError, match="member_events"):
        ObserverConfig(member_events="interpolated")
    with pytest.raises(ValueError, match="hub_omega"):
        Observer(NOMINAL).push([0.0, 0.001, 0.002], [1.0, 1.0, 1.0], [1.0, 1.0])


def test_hub_at_stamps() -> None:
    class Hub:
        stamps_ns = np.array([1000, 2000, 3000, 9000, 10000], dtype=np.int64)
        omega0 = np.array([1.0, 2.0, 3.0, 9.0, 10.0])

    ns = np.array([500, 1000, 1500, 3000, 5000, 9500, 10000, 11000], dtype=np.int64)
    got = hub_at_stamps(Hub(), ns)
    np.testing.assert_array_equal(got[[1, 2, 3, 5, 6]], [1.0, 1.5, 3.0, 9.5, 10.0])
    assert np.isnan(got[[0, 4, 7]]).all()  # before, inside a 6 ms gap, after


def test_estimate_observer_without_hub_one_line(tmp_path: Path,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "out"
    assert cli.main(["estimate", str(ROOT / "bags" / "startup_demo"), "--out", str(out),
                     "--mode", "observer"]) == 2
    o, err = capsys.readouterr()
    lines = err.strip().splitlines()
    assert o == "" and len(lines) == 1 and "Traceback" not in err
    assert lines[0].startswith("powertrain-sim: error: ") and "/clutch_hub/joint_states" in lines[0]
    assert not out.exists()


def test_estimate_observer_end_to_end(tmp_path: Path, case) -> None:  # type: ignore[no-untyped-def]
    """A measurement with a hub channel (imported to /clutch_hub/joint_states) through
    `estimate --mode observer`: the bag's dtheta01 is the observer's, far from open loop's."""
    n = 600
    csv = tmp_path / "run.csv"
    rows = [f"{t:.3f},{w / RPM:.9f},{y / RPM:.9f}"
            for t, w, y in zip(case.trace.t[:n], case.trace.omega0[:n], case.hub[:n], strict=True)]
    csv.write_text("t_s,omega0_rpm,clutch_hub_rpm\n" + "\n".join(rows) + "\n")
    for mode in ("observer", "open-loop"):
        assert cli.main(["estimate", str(csv), "--out", str(tmp_path / mode), "--mode", mode]) == 0
    truth = case.frames[:n]
    err = {m: np.sqrt(np.mean((F.dtheta01(read_driveline(tmp_path / m).frames) - F.dtheta01(truth))
                              ** 2)) for m in ("observer", "open-loop")}
    assert err["observer"] <= 0.25 * err["open-loop"]
