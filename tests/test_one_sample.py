"""The one-sample compiled paths (``one_sample.step_one``, the observer's
``ensemble.observe_one``) give the general path's bits.

The node steps one sample per message through ``Estimator.push_ns`` (or the observer's),
which takes the one-sample call where numba's dispatchers are in use; ``estimate`` pushes
blocks through the general path. Both must give the same block, bit for bit, whatever the
stream holds: bad samples, gaps, a time reset, a diverged state, a window ring that has to
grow.
"""

from __future__ import annotations

import numpy as np
import pytest

from powertrain_sim import _jit
from powertrain_sim import estimator as E
from powertrain_sim.estimator import Block, Estimator, GateConfig
from powertrain_sim.models import frame as F
from powertrain_sim.observe import Observer, ObserverConfig
from powertrain_sim.observe import observer as O
from powertrain_sim.signals import startup_trace

FIELDS = ("frames", "published", "sub", "theta01_dot_pp", "rattle_23", "rattle_34",
          "stamps_ns", "window", "std")
T0 = 1_700_000_000_123_456_789


def _counting(monkeypatch: pytest.MonkeyPatch, module: object, name: str) -> list[int]:
    """Numba's dispatchers in use (as after the node's warm-up), and the one-sample calls
    counted: the test must go through the path it pins."""
    _jit.realize()
    seen: list[int] = []
    inner = getattr(module, name)

    def counted(*args):  # type: ignore[no-untyped-def]
        seen.append(1)
        return inner(*args)

    monkeypatch.setattr(module, name, counted)
    return seen


@pytest.fixture
def calls(monkeypatch: pytest.MonkeyPatch) -> list[int]:
    return _counting(monkeypatch, E, "step_one")


def _joined(blocks: list[Block], name: str) -> np.ndarray | None:
    if getattr(blocks[0], name) is None:
        assert all(getattr(b, name) is None for b in blocks)
        return None
    return np.concatenate([getattr(b, name) for b in blocks])


def _same_blocks(parts: list[Block], whole: Block) -> None:
    for name in FIELDS:
        got = _joined(parts, name)
        if got is None:
            assert getattr(whole, name) is None, name
        else:
            np.testing.assert_array_equal(got, getattr(whole, name), err_msg=name)


def _one_by_one_equals_a_block(est: Estimator, ref: Estimator, ns: np.ndarray,
                               w: np.ndarray) -> list[Block]:
    parts = [est.push_ns(ns[i:i + 1], w[i:i + 1]) for i in range(ns.size)]
    whole = ref.push_ns(ns, w)
    _same_blocks(parts, whole)
    assert est.counts == ref.counts
    assert [r.t for p in parts for r in p.resets] == [r.t for r in whole.resets]
    assert est.since_start_metrics() == ref.since_start_metrics()
    assert est.windowed_metrics() == ref.windowed_metrics()
    assert est.stepper.t == ref.stepper.t and est.stepper.a0 == ref.stepper.a0
    assert est.stepper.theta0 == ref.stepper.theta0
    np.testing.assert_array_equal(est.stepper.x, ref.stepper.x)
    return parts


@pytest.mark.parametrize(("model", "average"), [("4dof", True), ("4dof", False), ("2dof", True)])
def test_a_stream_with_bad_samples_gaps_and_a_time_reset(params, calls, model: str,
                                                         average: bool) -> None:
    tr = startup_trace(duration_s=0.6)
    ns = T0 + np.rint(tr.t * 1e9).astype(np.int64)
    w = tr.omega0.copy()
    w[40], w[41], w[60] = np.nan, -1.0, 1e5  # rejected by the gate
    ns[100:] += 200_000_000  # a gap: the model restarts
    ns[400:] -= 900_000_000  # time goes back: a confirmed new timeline
    est = Estimator(params, model=model, average=average)
    ref = Estimator(params, model=model, average=average)
    _one_by_one_equals_a_block(est, ref, ns, w)
    c = est.counts
    assert c.rejected >= 3 and c.gaps == 1 and c.time_resets == 1
    assert len(calls) > 400  # the running samples went through step_one


def test_a_diverged_state_restarts_the_model_as_the_general_path_does(params, calls) -> None:
    ns = T0 + np.arange(60, dtype=np.int64) * 1_000_000
    w = np.full(ns.size, 100.0)
    w[20:] = 9000.0  # rad/s, let through the gate: the hub cannot follow it in bounds
    gate = GateConfig(max_speed=1e5)
    est, ref = Estimator(params, gate=gate), Estimator(params, gate=gate)
    parts = _one_by_one_equals_a_block(est, ref, ns, w)
    assert est.counts.resets > 0 and sum(len(p.resets) for p in parts) == est.counts.resets
    assert len(calls) == ns.size - 1  # every sample after the first, the diverged included


def test_the_window_ring_grows_as_on_the_general_path(params, calls) -> None:
    # 10 kHz for 0.3 s: 3 000 rows in a 1.5 s window, more than the ring's first 2 048
    ns = T0 + np.arange(3000, dtype=np.int64) * 100_000
    w = 80.0 + 4.0 * np.sin(2 * np.pi * 25.0 * (ns - T0) * 1e-9)
    est, ref = Estimator(params), Estimator(params)
    _one_by_one_equals_a_block(est, ref, ns, w)
    assert est.window.rows == 3000 and len(calls) == 2999


@pytest.mark.parametrize("events", ["substep_end", "located"])
def test_the_observers_one_sample_path_gives_its_general_paths_bits(params, monkeypatch,
                                                                     events: str) -> None:
    seen = _counting(monkeypatch, O, "observe_one")
    n = 300
    t = np.arange(n) * 1e-3
    w = 80.0 + 4.0 * np.sin(2 * np.pi * 25.0 * t) + np.sin(2 * np.pi * 50.0 * t)
    hub = (Estimator(params).push(t, w).frames[:, F.OMEGA1]
           + 0.7 * np.random.default_rng(1).standard_normal(n))
    hub[100:110] = np.nan  # no measurement: predicting only
    ns = T0 + np.rint(t * 1e9).astype(np.int64)
    ns[200:] += 300_000_000  # a gap: the ensemble restarts
    cfg = ObserverConfig(seed=4, member_events=events)
    live, batch = Observer(params, cfg), Observer(params, cfg)
    parts = [live.push_ns(ns[i:i + 1], w[i:i + 1], hub[i:i + 1]) for i in range(n)]
    _same_blocks(parts, batch.push_ns(ns, w, hub))
    assert live.counts == batch.counts and live.counts.gaps == 1
    assert live.member_resets == batch.member_resets
    assert live.since_start_metrics() == batch.since_start_metrics()
    assert live.windowed_metrics() == batch.windowed_metrics()
    np.testing.assert_array_equal(live.z, batch.z)
    # all but the first and the three the gate held at the jump until it confirmed it
    assert len(seen) == n - 1 - GateConfig().confirm


def test_without_numbas_dispatchers_the_general_path_serves(params, monkeypatch) -> None:
    monkeypatch.setattr(_jit, "realized", lambda: False)
    monkeypatch.setattr(E, "step_one", None)  # would fail if called
    monkeypatch.setattr(O, "observe_one", None)
    est, ob = Estimator(params), Observer(params)
    for i in range(5):
        est.push_ns(np.array([T0 + i * 1_000_000]), np.array([80.0]))
        ob.push_ns(np.array([T0 + i * 1_000_000]), np.array([80.0]), np.array([79.0]))
    assert est.counts.accepted == ob.counts.accepted == 5
