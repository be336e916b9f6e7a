"""analyze: bag -> frames -> metrics, spectra and report; the decoder it reads with."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

from powertrain_sim.bag import read_flywheel
from powertrain_sim.bag.cdr import JointStateLayout, decode_joint_states
from powertrain_sim.estimator import Estimator
from powertrain_sim.models import frame as F
from powertrain_sim.offline import estimate_bag, synth_bag
from powertrain_sim.outputs import read_driveline
from powertrain_sim.report.analyze import analyze, stage_transitions
from powertrain_sim.report.write import report_html, write_analysis
from powertrain_sim.signals import startup_trace, transient_metrics
from powertrain_sim.signals.inputs import RPM

from .conftest import one_error_line

DURATION = 2.0


@pytest.fixture(scope="module")
def bags(tmp_path_factory: pytest.TempPathFactory, params) -> dict[str, Path]:
    tmp = tmp_path_factory.mktemp("analyze")
    synth_bag(startup_trace(duration_s=DURATION), tmp / "bare")
    estimate_bag(tmp / "bare", tmp / "none", params, average=False)
    estimate_bag(tmp / "bare", tmp / "mean", params)
    return {"bare": tmp / "bare", "none": tmp / "none", "mean": tmp / "mean", "tmp": tmp}


def _estimator(bags: dict[str, Path], params) -> tuple[Estimator, np.ndarray, np.ndarray]:
    """The estimator driven directly with the bag's samples on estimate's model time
    (stamps from the whole second of the first one), its frames and metric records."""
    src = read_flywheel(bags["bare"])
    est = Estimator(params)
    block = est.push_ns(src.stamps_ns, src.omega0)
    return est, block.frames, block.sub


@pytest.fixture(scope="module")
def direct(bags, params) -> np.ndarray:
    return _estimator(bags, params)[1]


def test_decoder_round_trip_and_independent_encoder() -> None:
    from rosbags.typesys import Stores, get_typestore

    names = ("a", "b", "c")
    lay = JointStateLayout.build(names)
    rng = np.random.default_rng(1)
    pos, vel, eff = (rng.normal(size=(5, 3)) for _ in range(3))
    ns = np.array([0, 1, 999_999_999, 1_000_000_000, 1_767_225_600_123_456_789])
    raws = lay.encode(ns, pos, vel, eff)
    ts = get_typestore(Stores.ROS2_JAZZY)
    js, hdr, tm = (ts.types[n] for n in ("sensor_msgs/msg/JointState", "std_msgs/msg/Header",
                                         "builtin_interfaces/msg/Time"))

    def other(frame: str, effort: np.ndarray) -> bytes:
        m = js(header=hdr(stamp=tm(sec=7, nanosec=5), frame_id=frame), name=list(names),
               position=pos[0], velocity=vel[0], effort=effort)
        return bytes(ts.serialize_cdr(m, "sensor_msgs/msg/JointState"))

    raws += [other("", eff[0]), other("base", eff[0]), other("bolt", eff[0]), other("", np.zeros(0))]
    out = decode_joint_states(raws, names)
    # 'base' is a layout of its own length, decoded as such; 'bolt' has its length but other
    # bytes outside the stamp and arrays: left to the general decoder
    assert out.ok.tolist() == [True] * 7 + [False, True]
    assert out.stamps_ns[6] == 7_000_000_005 and np.array_equal(out.position[6], pos[0])
    np.testing.assert_array_equal(out.stamps_ns[:5], ns)
    np.testing.assert_array_equal(out.position[:5], pos)
    np.testing.assert_array_equal(out.velocity[:5], vel)
    np.testing.assert_array_equal(out.effort[:5], eff)
    assert out.stamps_ns[5] == 7_000_000_005 and np.array_equal(out.effort[5], eff[0])
    assert np.isnan(out.effort[8]).all() and np.array_equal(out.velocity[8], vel[0])
    assert not decode_joint_states(raws[:5], ("a", "b", "x")).ok.any()  # other names


def test_frames_read_back_equal_the_estimators(bags, direct) -> None:
    rec = read_driveline(bags["none"])
    assert rec.frames.shape == direct.shape
    np.testing.assert_allclose(rec.frames[:, 0], direct[:, 0], atol=1e-9)  # ns stamps
    exact = [c for c in range(1, F.NCOL) if c != F.THETA12]  # theta12 = theta1 - theta2 here
    np.testing.assert_array_equal(rec.frames[:, exact], direct[:, exact])
    np.testing.assert_allclose(rec.frames[:, F.THETA12], direct[:, F.THETA12], rtol=0, atol=1e-12)
    assert rec.params is not None and rec.input_counts["accepted"] == direct.shape[0]


def test_analyze_metrics_equal_estimates(bags, direct, params) -> None:
    """On estimate's bag (instantaneous states) analyze's metrics are those of the
    estimator's frames; over the whole bag they are what estimate printed."""
    window = (0.2005, 1.4995)  # edges between samples
    a = analyze(bags["none"], params, window=window)
    ref = transient_metrics(direct, params.b, window)
    for k in ("theta01_dot_max", "theta01_dot_min", "theta01_dot_pp", "rattle_23", "rattle_34",
              "loss_fraction_23", "loss_fraction_34", "n"):
        assert getattr(a.metrics, k) == getattr(ref, k), k
    assert a.metrics.t_max == pytest.approx(ref.t_max, abs=1e-9)
    # the metric topics at the window's last row: the estimator's sliding window (1.5 s,
    # at every substep end) ending there
    est, frames, sub = _estimator(bags, params)
    run = a.from_running
    t = frames[:, F.T]
    assert run["window_end_s"] == pytest.approx(1.499) and run["window_start_s"] == pytest.approx(-0.001)
    keep = (t > t[1499] - 1.5) & (t <= t[1499])
    ref_sub = transient_metrics(frames[keep], params.b, sub=sub[keep])
    assert run["rattle_23_pct"] == pytest.approx(ref_sub.rattle_23, rel=1e-9)
    assert run["rattle_34_pct"] == pytest.approx(ref_sub.rattle_34, rel=1e-9)
    assert run["theta01_dot_pp_rpm"] == pytest.approx(ref_sub.theta01_dot_pp / RPM, rel=1e-12)
    whole = analyze(bags["none"], params, window=(0.0, DURATION))
    # the recorded 1 kHz frames are a subset of the substep ends: never a wider pp
    assert whole.metrics.theta01_dot_pp <= est.since_start_metrics().theta01_dot_pp
    assert whole.from_running["theta01_dot_pp_rpm"] == pytest.approx(
        est.windowed_metrics().to_json()["theta01_dot_pp_rpm"], rel=1e-12)


def test_mean_filtered_bag_and_bare_bag(bags, params) -> None:
    """A mean-filtered recording: states are averages, its rattle from the running topics
    still equals the instantaneous one. A bare bag is run through the model first and
    gives the instantaneous metrics; the default window is the detected start-up."""
    bare = analyze(bags["bare"], params)
    mean = analyze(bags["mean"], params, window=bare.window)
    assert bare.estimated and not mean.estimated
    assert bare.window_source == "start-up event" and bare.window[1] - bare.window[0] == 1.5
    assert mean.from_running["rattle_23_pct"] == pytest.approx(bare.from_running["rattle_23_pct"],
                                                              rel=1e-9)
    # averaging over 1 ms lowers the peaks, never raises them
    assert mean.metrics.theta01_dot_max <= bare.metrics.theta01_dot_max
    assert mean.metrics.theta01_dot_pp == pytest.approx(bare.metrics.theta01_dot_pp, rel=0.1)
    assert bare.input_counts["accepted"] == int(DURATION * 1000) + 1
    assert any(k.startswith("input bag: ") for k in bare.custom_data)


def test_stage_transitions_count_boundary_crossings() -> None:
    th = np.array([0.0, 0.07, 0.05, 0.07, 0.0, -0.04, 0.0])  # phi_I_d 0.06, phi_I_c 0.035
    assert stage_transitions(th, 0.035, 0.06) == {"drive": 4, "coast": 2, "total": 6}


def test_spectra_see_the_input_orders(bags, params) -> None:
    """The flywheel acceleration spectrogram has order 2 where the speed says (1.0-1.5 s:
    flare at 1600 rpm, order 2 at 53.3 Hz)."""
    a = analyze(bags["none"], params, window=(0.0, DURATION))
    spec = a.spectra["d2theta0"]
    late = (spec.t > 1.1) & (spec.t < 1.4)
    peak = spec.f[np.argmax(spec.amplitude[:, late], axis=0)]
    speed = a.orders[0].speed_rpm[late]
    assert np.abs(peak - 2 * speed / 60).max() <= spec.f[1] - spec.f[0]


def test_report_files_self_contained(bags, params) -> None:
    out = bags["tmp"] / "report"
    a = analyze(bags["none"], params)
    files = write_analysis(a, out)
    names = {f.name for f in files}
    assert {"report.html", "metrics.json", "time.png", "orders.png", "envelope.png"} <= names
    for f in files:
        if f.suffix == ".png":
            assert f.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    html = (out / "report.html").read_text()
    # interactive figures, plotly.js inline (tests/test_report.py checks them in a browser)
    assert not re.findall(r'<script[^>]*src=', html) and "<img" not in html
    assert html.count('class="plotly-graph-div"') == 8
    m = json.loads((out / "metrics.json").read_text())
    assert m["metrics"]["theta01_dot_pp_rpm"] == pytest.approx(a.metrics.theta01_dot_pp * 60 / (2 * np.pi))
    assert m["input_counts"]["rejected"] == 0 and m["paper_table2"]["experiment"]["t_max_s"] == 0.44


@pytest.mark.parametrize("extra", [("--window", "3", "2"), ("--window", "50", "60"),
                                   ("--stft-overlap", "1"), ("--stft-window", "5")])
def test_cli_bad_input_one_line(bags, extra: tuple[str, ...], capsys) -> None:
    one_error_line(capsys, ["analyze", str(bags["none"]), "--out", str(bags["tmp"] / "bad"), *extra])
    assert not (bags["tmp"] / "bad").exists()


def test_cli_not_a_bag(tmp_path: Path, capsys) -> None:
    line = one_error_line(capsys, ["analyze", str(tmp_path), "--out", str(tmp_path / "o")])
    assert "not a rosbag2 bag" in line



def test_order_topic_equals_analyze_order_tracks(bags, params) -> None:
    """estimate's driveline/orders (the live tracker, as the node runs it) holds, at its
    column times, analyze's order tracks and clutch band of the same bag (whole-recording
    window: the same grid), to rounding."""
    from powertrain_sim.bag import open_bag
    from powertrain_sim.signals.orders import NAMES

    rec = read_driveline(bags["mean"])
    a = analyze(bags["mean"], params, window=(float(rec.frames[0, F.T]), float(rec.frames[-1, F.T])))
    with open_bag(bags["mean"]) as r:
        raws = [bytes(d) for c, _, d in r.messages() if c.topic == "/driveline/orders"]
    js = decode_joint_states(raws, NAMES)
    assert js.ok.all() and len(raws) > 20
    t = (js.stamps_ns - rec.t0_ns) * 1e-9
    spec_t = a.orders[0].t
    j = np.searchsorted(spec_t, t - 1e-7)
    assert np.all(np.abs(spec_t[j] - t) < 1e-6)  # every live column is one of analyze's
    assert np.all(np.diff(j) == 4)  # every 4th slice: 15.6 Hz at 1 kHz, hop 16
    for k, track in enumerate(a.orders):
        np.testing.assert_allclose(js.position[:, k], track.amplitude[j] / RPM, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(js.effort[:, k], track.speed_rpm[j], rtol=1e-9)
    assert a.clutch_band is not None and np.isfinite(a.clutch_band[j]).all()
    np.testing.assert_allclose(js.position[:, 3], a.clutch_band[j] / RPM, rtol=1e-9, atol=1e-9)
    assert np.nanmax(js.position[:, 0]) > 10.0  # order 2 excites the clutch: not all zeros


def test_report_lists_events_and_episodes(bags, params) -> None:
    a = analyze(bags["bare"], params)
    kinds = [e["kind"] for e in a.events]
    assert kinds.count("start-up") == 1 and "rattle episode" in kinds
    ep = next(e for e in a.events if e["kind"] == "rattle episode")
    assert ep["duration_s"] >= 0.5 and ep["peak_rattle_pct"] > 30.0
    html = report_html(a, {})  # the events table: no PNGs needed
    assert "Events and rattle episodes" in html and "rattle episode, pair" in html
