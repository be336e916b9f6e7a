"""The live monitor without DDS: input rate, levels, start-up events (wall clock injected)."""

from __future__ import annotations

import numpy as np

from powertrain_sim.live import OK, STALE, WARN, LiveSession


class FakeClock:
    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


def test_input_rate_counts_samples_not_calls(params) -> None:
    clock = FakeClock()
    s = LiveSession(params, clock=clock)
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
    s = LiveSession(params, clock=clock)
    assert s.status().level == STALE
    s.push(np.arange(100) * 1e-3, np.full(100, 80.0))
    assert s.status().level == OK
    s.push(np.array([0.2, 0.2]), np.array([80.0, np.nan]))  # after a gap, then a NaN
    st = s.status()
    assert st.level == WARN and "rejected" in st.message and st.values["input_nonfinite"] == "1"
    assert s.status().level == OK  # only new rejections warn
    clock.now += s.thresholds.stale_after_s + 0.1
    assert s.status().level == STALE
