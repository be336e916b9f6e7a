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


def test_far_future_outlier_rejected_without_becoming_the_latest(params) -> None:
    tr = startup_trace(duration_s=0.4)
    t = tr.t.copy()
    t[200] = 1e6  # one sample stamped far in the future
    est = Estimator(params)
    block = est.push(t, tr.omega0)
    c = est.counts
    assert (c.future, c.backwards, c.gaps, c.time_resets) == (1, 0, 0, 0)
    assert c.accepted == t.size - 1 == block.frames.shape[0]
    np.testing.assert_array_equal(block.frames[:, F.T], np.delete(t, 200))


def test_stream_that_restarts_behind_reinitialises(params) -> None:
    """A looped replay (the stream starts again at its first stamp) re-initialises the
    model like a gap: every sample of the second pass is stepped, counted as one reset."""
    tr = startup_trace(duration_s=0.3)
    t = np.concatenate([tr.t, tr.t])
    w = np.concatenate([tr.omega0, tr.omega0])
    for split in (None, 1):  # one block, or sample by sample (the node)
        est = Estimator(params)
        if split is None:
            frames = est.push(t, w).frames
        else:
            frames = np.concatenate([est.push(a, b).frames for a, b in zip(t, w, strict=True)])
        c = est.counts
        assert (c.time_resets, c.backwards, c.gaps) == (1, 0, 0)
        assert frames.shape[0] == t.size
        n = tr.t.size
        # the second pass starts from equilibrium as the first did: the same trajectory
        # (but the flywheel angle, which a reset keeps counting)
        rel = np.delete(np.arange(F.NCOL), F.THETA0)
        np.testing.assert_array_equal(frames[n:, rel], frames[:n, rel])


def test_single_backwards_sample_is_only_rejected(params) -> None:
    tr = startup_trace(duration_s=0.3)
    t = tr.t.copy()
    t[150] = t[10]
    est = Estimator(params)
    ref = Estimator(params).push(np.delete(t, 150), np.delete(tr.omega0, 150)).frames
    frames = est.push(t, tr.omega0).frames
    assert (est.counts.backwards, est.counts.time_resets) == (1, 0)
    np.testing.assert_array_equal(frames, ref)


def test_held_samples_rejected_when_the_input_ends(params) -> None:
    tr = startup_trace(duration_s=0.2)
    est = Estimator(params)
    est.push(tr.t, tr.omega0)
    est.push(np.array([tr.t[-1] + 5.0, tr.t[-1] + 5.001]), np.array([80.0, 80.0]))
    assert est.gate.held == 2 and est.counts.gaps == 0
    est.finish()
    assert est.gate.held == 0 and est.counts.future == 2


def test_stamps_in_nanoseconds_come_back_exactly(params) -> None:
    """Epoch stamps (int64 ns) travel through the model and come back unchanged: the
    origin is subtracted as an integer, not through float seconds since 1970."""
    tr = startup_trace(duration_s=0.3)
    ns = 1_767_225_600_123_456_789 + np.rint(tr.t * 1e9).astype(np.int64) + 7
    est = Estimator(params)
    block = est.push_ns(ns, tr.omega0)
    assert est.origin_ns == 1_767_225_600 * 10**9
    np.testing.assert_array_equal(block.stamps_ns, ns)
    t_max = block.frames[np.argmax(block.frames[:, F.OMEGA0] - block.frames[:, F.OMEGA1]), F.T]
    assert round(t_max * 1e9) == round(t_max, 9) * 1e9  # model times are whole nanoseconds
