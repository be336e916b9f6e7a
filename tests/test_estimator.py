"""The pipeline's input gate: every kind of bad sample is counted and never reaches the model."""

from __future__ import annotations

import numpy as np

from powertrain_sim.estimator import Estimator
from powertrain_sim.models import frame as F
from powertrain_sim.signals import startup_trace


def test_bad_samples_counted_and_skipped(params) -> None:
    tr = startup_trace(duration_s=0.5)
    t, w = tr.t.copy(), tr.omega0.copy()
    w[50], w[60], w[70], t[80] = np.nan, -3.0, 1e5, np.inf
    t[90] = t[89]  # repeated stamp
    t[100] = t[98]  # backwards
    est = Estimator(params)
    block = est.push(t, w)
    c = est.counts
    assert (c.nonfinite, c.negative, c.absurd, c.repeated, c.backwards) == (2, 1, 1, 1, 1)
    assert c.accepted + c.rejected == t.size
    assert block.frames.shape[0] == c.accepted
    assert np.all(np.isfinite(block.frames)) and np.all(np.diff(block.frames[:, F.T]) > 0)


def test_gap_reinitialises_and_keeps_every_sample(params) -> None:
    tr = startup_trace(duration_s=0.6)
    t = tr.t.copy()
    t[300:] += 0.5  # half a second without data
    est = Estimator(params)
    block = est.push(t, tr.omega0)
    assert est.counts.gaps == 1 and block.frames.shape[0] == t.size
    np.testing.assert_array_equal(block.frames[:, F.T], t)


def test_single_samples_equal_one_block(params) -> None:
    tr = startup_trace(duration_s=0.3)
    one = Estimator(params).push(tr.t, tr.omega0)
    live = Estimator(params)
    parts = [live.push(a, b) for a, b in zip(tr.t, tr.omega0, strict=True)]
    assert np.array_equal(np.concatenate([p.frames for p in parts]), one.frames)
    assert np.array_equal(np.concatenate([p.rattle_23 for p in parts]), one.rattle_23)
