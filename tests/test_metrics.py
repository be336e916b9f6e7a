"""Eqs. (8)-(9): analytic cases, and streaming accumulators against the batch function."""

from __future__ import annotations

import numpy as np
import pytest

from powertrain_sim.integrate import Stepper
from powertrain_sim.models import frame as F
from powertrain_sim.signals import RunningMetrics, startup_trace, transient_metrics

B = 1e-4


def _frames(d23: np.ndarray, d34: np.ndarray, w: np.ndarray | None = None) -> np.ndarray:
    fr = np.zeros((d23.size, F.NCOL))
    fr[:, F.T] = np.arange(d23.size) * 1e-3
    fr[:, F.DELTA23], fr[:, F.DELTA34] = d23, d34
    if w is not None:
        fr[:, F.OMEGA0] = w
    return fr


def test_rattle_analytic_cases() -> None:
    n = 1000
    on23, on34 = np.full(n, B / 2 + 1e-6), np.full(n, -B / 2 - 1e-6)
    m = transient_metrics(_frames(on23, on34), B)
    assert m.rattle_23 == 0.0 and m.rattle_34 == 0.0 and m.loss_fraction_23 == 0.0
    # both pairs across on the other flank the whole time: departure b + 1 um, ~101 %
    m = transient_metrics(_frames(-on23, -on34), B)
    assert m.rattle_23 == pytest.approx((B + 1e-6) / B * 100) == m.rattle_34
    # half the window at mid-band (departure b/2): sqrt(0.5 (b/2)^2) / b = 35.36 %
    d = on23.copy()
    d[: n // 2] = 0.0
    m = transient_metrics(_frames(d, on34), B)
    assert m.rattle_23 == pytest.approx(100 * np.sqrt(0.5) / 2, rel=1e-9)
    assert m.loss_fraction_23 == pytest.approx(0.5)


def test_pp_max_min_and_t_max() -> None:
    w = np.sin(np.linspace(0, 3 * np.pi, 301)) * np.linspace(1, 2, 301)
    w[100] = -5.0
    m = transient_metrics(_frames(np.zeros(301), np.zeros(301), w), B)
    assert m.theta01_dot_min == -5.0 and m.theta01_dot_pp == pytest.approx(w.max() + 5.0)
    assert m.t_max == pytest.approx(0.1)


def test_window_selects_samples() -> None:
    w = np.arange(100.0)
    m = transient_metrics(_frames(np.zeros(100), np.zeros(100), w), B, window=(0.010, 0.020))
    assert m.n == 11 and m.theta01_dot_max == 20.0 and m.theta01_dot_min == 10.0
    with pytest.raises(ValueError, match="no samples"):
        transient_metrics(_frames(np.zeros(100), np.zeros(100), w), B, window=(5.0, 6.0))


def test_streaming_equals_batch_on_simulated_startup(params) -> None:
    tr = startup_trace(duration_s=1.5)
    frames = Stepper(params).step(tr.t, tr.omega0).frames
    batch = transient_metrics(frames, params.b)
    acc = RunningMetrics(params.b)
    rng = np.random.default_rng(3)
    cuts = np.sort(rng.choice(np.arange(1, frames.shape[0]), size=60, replace=False))
    running = [acc.update(part) for part in np.split(frames, cuts)]
    stream = acc.value()
    for k in ("theta01_dot_max", "theta01_dot_min", "theta01_dot_pp", "t_max", "n",
              "loss_fraction_23", "loss_fraction_34"):
        assert getattr(stream, k) == getattr(batch, k), k
    assert stream.rattle_23 == pytest.approx(batch.rattle_23, rel=1e-12)
    assert stream.rattle_34 == pytest.approx(batch.rattle_34, rel=1e-12)
    # the running values after each sample equal the batch value over the prefix
    pp = np.concatenate([r["theta01_dot_pp"] for r in running])
    r23 = np.concatenate([r["rattle_23"] for r in running])
    for j in (10, 400, 777, frames.shape[0] - 1):
        prefix = transient_metrics(frames[: j + 1], params.b)
        assert pp[j] == prefix.theta01_dot_pp
        assert r23[j] == pytest.approx(prefix.rattle_23, rel=1e-12)
    # and they do not depend on the block split
    whole = RunningMetrics(params.b).update(frames)
    assert np.array_equal(whole["rattle_34"], np.concatenate([r["rattle_34"] for r in running]))


def test_reset_starts_new_window() -> None:
    acc = RunningMetrics(B)
    acc.update(_frames(np.zeros(10), np.zeros(10), np.full(10, 9.0)))
    acc.reset()
    with pytest.raises(ValueError):
        acc.value()
    acc.update(_frames(np.full(5, B), np.full(5, -B), np.full(5, 1.0)))
    assert acc.value().theta01_dot_max == 1.0 and acc.value().rattle_23 == 0.0
