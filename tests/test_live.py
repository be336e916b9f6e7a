"""The live monitor without DDS: input rate, levels, start-up events (wall clock injected)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from powertrain_sim.live.monitor import OK, STALE, WARN, Monitor
from powertrain_sim.models import frame as F


class FakeClock:
    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


def test_input_rate_counts_samples_not_calls(params) -> None:
    clock = FakeClock()
    s = Monitor(params, clock=clock)
    s.push(np.arange(200) * 1e-3, np.full(200, 80.0))  # one block of 200 samples
    assert s.input_rate_hz == 200.0
    for k in range(200, 500):  # then one sample at a time, 1 ms apart
        clock.now += 1e-3
        s.push(k * 1e-3, 80.0)
    assert s.input_rate_hz == 500.0  # all within the last second
    clock.now += 0.7505  # off the 1 ms grid: no sample sits at exactly 1 s of age
    s.push(0.5, 80.0)
    assert s.input_rate_hz == 1 + 300 - 50  # the block and the 50 oldest singles aged out


def test_levels(params) -> None:
    clock = FakeClock()
    s = Monitor(params, clock=clock)
    assert s.status().level == STALE
    s.push(np.arange(100) * 1e-3, np.full(100, 80.0))
    assert s.status().level == OK
    s.push(np.array([0.2, 0.2]), np.array([80.0, np.nan]))  # after a gap, then a NaN
    st = s.status()
    assert st.level == WARN and "rejected" in st.message and st.values["input_nonfinite"] == "1"
    assert s.status().level == OK  # only new rejections warn
    clock.now += s.thresholds.stale_after_s + 0.1
    assert s.status().level == STALE


def _joint_states(ns: np.ndarray, names: tuple[str, ...], speed: float) -> list[bytes]:
    from powertrain_sim.bag.cdr import JointStateLayout

    lay = JointStateLayout.build(names)
    n, k = ns.size, len(names)
    return lay.encode(ns, np.zeros((n, k)), np.full((n, k), speed), np.zeros((n, k)))


def test_session_holds_input_until_the_clock_and_keeps_stamps(params, tmp_path) -> None:
    """Without DDS: messages that arrive before simulated time has a clock are held and
    recorded at the first clock; outputs carry the input stamps exactly (int64 ns); other
    layouts go through the general decoder, wrong joints are counted; the bag is finalised."""
    from powertrain_sim.bag import bag_summary
    from powertrain_sim.live.session import InputSpec, LiveSession, RecordingSpec
    from powertrain_sim.outputs import OUTPUT_TOPICS

    now = [0]
    logged: list[str] = []
    names = {n: "/" + n for n, _ in OUTPUT_TOPICS}
    rec = RecordingSpec(tmp_path, "/flywheel/joint_states", True, names, {})
    s = LiveSession(Monitor(params), InputSpec(), lambda: now[0], FakeClock(),
                    lambda text, _err: logged.append(text), rec)
    stamps = 1_767_225_600_000_000_000 + 123 + np.arange(8, dtype=np.int64) * 1_000_000
    raws = _joint_states(stamps[:6], ("flywheel",), 80.0)
    raws.append(_joint_states(stamps[6:7], ("crankshaft", "flywheel"), 81.0)[0])  # another layout
    raws.append(_joint_states(stamps[7:8], ("crankshaft",), 82.0)[0])  # no flywheel joint
    published: list = []
    for raw in raws[:5]:
        s.receive(raw)
    assert s.drain(published.append) == [] and not published and len(s.unclocked) == 5
    now[0] = 1_767_225_601_000_000_000
    for raw in raws[5:]:
        s.receive(raw)
    s.drain(published.append)
    out = np.concatenate([m.stamps_ns for m in published])
    np.testing.assert_array_equal(out, stamps[:7])
    assert s.skipped["wrong_joint"] == 1 and any("wrong_joint" in t for t in logged)
    assert s.estimator.counts.accepted == 7
    bag = s.close(published.append, {"powertrain_sim.test": "yes"})
    info = bag_summary(bag)
    counts = {t["topic"]: t["count"] for t in info["topics"]}
    assert counts["/flywheel/joint_states"] == 8 and counts["/driveline/clutch"] == 7
    assert info["custom_data"]["powertrain_sim.test"] == "yes"


def test_the_recording_holds_every_published_message_at_its_stamp(params, tmp_path) -> None:
    """Single rows (the node's one sample a drain, recorded without a look-up per
    message) and a block (a burst taken at once) alike: each output topic's recorded
    messages are the published bytes, logged at their stamps, in order."""
    from powertrain_sim.bag.reader import open_bag
    from powertrain_sim.live.session import InputSpec, LiveSession, RecordingSpec
    from powertrain_sim.outputs import OUTPUT_TOPICS

    names = {n: "/" + n for n, _ in OUTPUT_TOPICS}
    now = [1_767_225_601_000_000_000]
    rec = RecordingSpec(tmp_path, "/flywheel/joint_states", True, names, {})
    s = LiveSession(Monitor(params), InputSpec(), lambda: now[0], FakeClock(),
                    lambda _text, _err: None, rec)
    stamps = 1_767_225_600_000_000_000 + 7 + np.arange(40, dtype=np.int64) * 1_000_000
    raws = _joint_states(stamps, ("flywheel",), 80.0)
    published: list = []
    for raw in raws[:25]:  # one at a time
        s.receive(raw)
        s.drain(published.append)
    for raw in raws[25:]:  # then 15 in one drain
        s.receive(raw)
    s.drain(published.append)
    assert [m.stamps_ns.size for m in published] == [1] * 25 + [15]
    bag = s.close(published.append)
    got: dict[str, list[tuple[int, bytes]]] = {}
    with open_bag(bag) as reader:
        for conn, log_ns, data in reader.messages():
            got.setdefault(conn.topic, []).append((log_ns, bytes(data)))
    for topic, _ in OUTPUT_TOPICS:
        want = [(int(t), d) for m in published
                for t, d in zip(m.stamps_ns, m.messages(topic), strict=True)]
        assert got["/" + topic] == want, topic


def test_session_recovers_when_the_clock_jumps_back(params) -> None:
    """Float64 input is stamped on arrival: a /clock that jumps back (a replay started
    again) makes a stream behind the last stamp; after three samples it is the timeline,
    logged once, and every later sample is stepped."""
    from powertrain_sim.bag.cdr import encode_float64
    from powertrain_sim.live.session import InputSpec, LiveSession

    now = [0]
    logged: list[str] = []
    s = LiveSession(Monitor(params), InputSpec(float64=True), lambda: now[0], FakeClock(),
                    lambda text, _err: logged.append(text))
    out: list = []
    raws = encode_float64(np.full(400, 80.0))
    base = 1_767_225_600 * 10**9
    for i in range(400):
        now[0] = base + (i if i < 200 else i - 200) * 1_000_000  # back to the start at 200
        s.receive(raws[i])
        s.drain(out.append)
    c = s.estimator.counts
    assert (c.time_resets, c.backwards, c.accepted) == (1, 0, 400)
    assert sum(m.stamps_ns.size for m in out) == 400
    assert sum("jumped back" in t for t in logged) == 1


def _burst(seconds: float = 8.0) -> tuple[np.ndarray, np.ndarray]:
    """Idle at 800 rpm, steady but for 2 s of a strong order-2 ripple (2-4 s): gear rattle."""
    from powertrain_sim.signals.inputs import RPM

    t = np.arange(int(seconds * 1000)) * 1e-3
    on = (t >= 2.0) & (t < 4.0)
    return t, (800.0 + 60.0 * np.sin(2 * np.pi * 2 * 800 / 60 * t) * on) * RPM


def test_the_node_detects_50_ms_of_rows_at_a_time_with_the_same_results(params) -> None:
    """The live session steps each sample alone (``step_one_ns``) and runs the detectors
    once ``DETECT_EVERY_S`` of rows wait: the events, order columns and status are those of
    one block detected at once, and each event comes out within that span of its row."""
    from powertrain_sim.live.session import DETECT_EVERY_S

    t, w = _burst()
    ns = 1_700_000_000_000_000_000 + np.round(t * 1e9).astype(np.int64)
    whole = Monitor(params, clock=FakeClock())
    want = whole.push_ns(ns, w)[1]
    live = Monitor(params, clock=FakeClock())
    got, cols, late = [], [], []
    for i in range(ns.size):
        live.step_one_ns(int(ns[i]), float(w[i]))
        found = live.detect(DETECT_EVERY_S)
        got += found
        cols += live.order_columns
        late += [t[i] - e.t_event for e in found]
    got += live.detect()
    cols += live.order_columns
    assert [e.kind for e in want].count("rattle episode start") == 2  # the case has events
    assert [e.to_json() for e in got] == [e.to_json() for e in want]
    assert min(late) >= 0 and max(late) <= DETECT_EVERY_S + 1.5e-3
    assert len(cols) == len(whole.order_columns) > 10
    for a, b in zip(cols, whole.order_columns, strict=True):
        assert a.t == b.t and np.array_equal(a.amplitude, b.amplitude)
    assert live.status() == whole.status()


def test_levels_follow_the_window_with_hysteresis(params) -> None:
    """WARN (or ERROR) during a rattle burst, OK within one metrics window after the gears
    stop rattling; each level entered and left once (no flicker at a threshold)."""
    from powertrain_sim.live.monitor import ERROR

    t, w = _burst()
    s = Monitor(params, clock=FakeClock())
    levels, quiet = [], 0.0
    for i in range(0, t.size, 50):
        block, _ = s.push(t[i:i + 50], w[i:i + 50])
        lost = block.sub[:, [F.SUB_LOSS23, F.SUB_LOSS34]].sum(axis=1) > 0
        if lost.any():
            quiet = float(block.frames[lost, F.T][-1])  # the last substep off a flank so far
        levels.append((float(t[i + 49]), s.status().level))
    assert quiet > 4.0  # the gears rattle a little past the ripple
    assert [lv for tt, lv in levels if 2.6 < tt < 4.0] and all(
        lv >= WARN for tt, lv in levels if 2.6 < tt < 4.0)
    assert any(lv == ERROR for _, lv in levels)
    assert all(lv == OK for tt, lv in levels if tt >= quiet + s.estimator.window.window_s + 0.05)
    changes = [b for a, b in itertools.pairwise(levels) if a[1] != b[1]]
    assert [lv for _, lv in changes] == [WARN, ERROR, WARN, OK]


def test_hysteresis_rule() -> None:
    from powertrain_sim.live.monitor import ERROR, hysteresis

    assert hysteresis(OK, 30.0, 30.0, 60.0) == OK  # entered only above
    assert hysteresis(OK, 30.1, 30.0, 60.0) == WARN
    assert hysteresis(WARN, 27.1, 30.0, 60.0) == WARN  # left only below 90 %
    assert hysteresis(WARN, 26.9, 30.0, 60.0) == OK
    assert hysteresis(ERROR, 54.5, 30.0, 60.0) == ERROR
    assert hysteresis(ERROR, 53.9, 30.0, 60.0) == WARN
    assert hysteresis(ERROR, 1.0, 30.0, 60.0) == OK


def test_rattle_episodes_and_reset(params) -> None:
    """The burst makes one episode per pair: a start once the windowed rattle has been above
    rattle_warn_pct for episode_min_s, an end below 90 % of it, with its summary; split
    into blocks or not, the same events. reset_metrics clears windows and episodes."""
    t, w = _burst()
    whole = Monitor(params, clock=FakeClock())
    events = whole.push(t, w)[1]
    eps = [e for e in events if e.kind.startswith("rattle episode")]
    assert sorted((e.pair, e.phase) for e in eps) == [("23", "end"), ("23", "start"),
                                                      ("34", "end"), ("34", "start")]
    live = Monitor(params, clock=FakeClock())
    split = [e for i in range(0, t.size, 7) for e in live.push(t[i:i + 7], w[i:i + 7])[1]]
    assert [e.to_json() for e in split if e.kind.startswith("rattle")] == [e.to_json() for e in eps]
    for e in eps:
        j = e.to_json()
        assert 2.0 < j["t_start_s"] < 3.0
        if e.phase == "start":
            assert j["duration_s"] == pytest.approx(0.5, abs=1e-3)
        else:
            assert j["duration_s"] > 2.0 and j["peak_rattle_pct"] > j["mean_rattle_pct"] > 30.0
            assert 730 < j["speed_min_rpm"] < 750 and 850 < j["speed_max_rpm"] < 870
            assert j["dominant_order"] == "order_2"
    # reset in the middle of the burst: the episode in progress and the window are gone
    m = Monitor(params, clock=FakeClock())
    m.push(t[:3000], w[:3000])
    assert m.episodes.active == {"23": True, "34": True} and m.status().level >= WARN
    m.reset_metrics()
    assert m.estimator.window.rows == 0 and m.episodes.active == {"23": False, "34": False}
    assert m.status().level == OK
    rest = m.push(t[3000:], w[3000:])[1]
    assert [e.phase for e in rest if e.kind.startswith("rattle")].count("end") == 2  # new ones


def test_shutdown_event(params) -> None:
    from powertrain_sim.signals import shutdown_trace
    from powertrain_sim.signals.inputs import RPM

    tr = shutdown_trace()
    m = Monitor(params, clock=FakeClock())
    events = [e for i in range(0, tr.t.size, 13) for e in m.push(tr.t[i:i + 13], tr.omega0[i:i + 13])[1]]
    downs = [e for e in events if e.kind == "shut-down"]
    assert len(downs) == 1
    ev = downs[0]
    above = np.flatnonzero(tr.omega0 >= 600 * RPM)
    rest = np.flatnonzero(tr.omega0 < 50 * RPM)
    assert ev.t_start == pytest.approx(tr.t[above[-1]]) and ev.t_end == pytest.approx(tr.t[rest[0]])
    whole = Monitor(params, clock=FakeClock()).push(tr.t, tr.omega0)[1]
    assert [e.to_json() for e in whole if e.kind == "shut-down"] == [ev.to_json()]
    assert ev.to_json()["theta01_dot_pp_rpm"] > 0
