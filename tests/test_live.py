"""The live monitor without DDS: input rate, levels, start-up events (wall clock injected)."""

from __future__ import annotations

import numpy as np

from powertrain_sim.live import OK, STALE, WARN, Monitor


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
    from powertrain_sim.live import InputSpec, LiveSession, RecordingSpec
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


def test_session_recovers_when_the_clock_jumps_back(params) -> None:
    """Float64 input is stamped on arrival: a /clock that jumps back (a replay started
    again) makes a stream behind the last stamp; after three samples it is the timeline,
    logged once, and every later sample is stepped."""
    from powertrain_sim.bag.cdr import encode_float64
    from powertrain_sim.live import InputSpec, LiveSession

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
