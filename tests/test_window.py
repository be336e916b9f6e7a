"""Sliding-window metrics against the batch function over the same rows; splits; reset."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from powertrain_sim.estimator import Estimator
from powertrain_sim.models import frame as F
from powertrain_sim.signals import startup_trace, transient_metrics
from powertrain_sim.signals.window import WindowedMetrics


@pytest.fixture(scope="module")
def run(params) -> tuple[np.ndarray, np.ndarray]:
    tr = startup_trace(duration_s=3.0)
    block = Estimator(params).push(tr.t, tr.omega0)
    assert block.sub is not None
    return block.frames, block.sub


def test_window_equals_batch_over_the_same_rows(params, run) -> None:
    frames, sub = run
    width = 0.25  # short, so the window slides far (and the ring grows from 64 rows)
    out = WindowedMetrics(params.b, width, capacity=64).update(frames, sub)
    t = frames[:, F.T]
    assert np.max(out[:, 1]) > 10.0  # the start-up rattles: a test that can fail
    for i in range(0, t.size, 7):
        keep = (t > t[i] - width) & (np.arange(t.size) <= i)
        ref = transient_metrics(frames[keep], params.b, sub=sub[keep])
        assert out[i, 0] == ref.theta01_dot_pp and out[i, 5] == ref.t_max
        assert out[i, 3] == ref.theta01_dot_max and out[i, 4] == ref.theta01_dot_min
        assert out[i, 8] == ref.n
        assert out[i, 1] == pytest.approx(ref.rattle_23, rel=1e-9, abs=1e-12)
        assert out[i, 2] == pytest.approx(ref.rattle_34, rel=1e-9, abs=1e-12)
        assert out[i, 6] == pytest.approx(ref.loss_fraction_23, rel=1e-12, abs=0)


def test_block_splits_give_the_same_bits(params, run) -> None:
    frames, sub = run
    one = WindowedMetrics(params.b, 0.5, capacity=16).update(frames, sub)
    rng = np.random.default_rng(3)
    cuts = np.unique(np.concatenate([[0], rng.integers(0, frames.shape[0], 60), [frames.shape[0]]]))
    acc = WindowedMetrics(params.b, 0.5, capacity=16)
    parts = [acc.update(frames[a:b], sub[a:b]) for a, b in itertools.pairwise(cuts)]
    singles = WindowedMetrics(params.b, 0.5, capacity=16)
    rows = [singles.update(frames[i:i + 1], sub[i:i + 1]) for i in range(0, 800)]
    assert np.array_equal(np.concatenate(parts), one, equal_nan=True)
    assert np.array_equal(np.concatenate(rows), one[:800], equal_nan=True)


def test_estimator_publishes_the_window_and_keeps_since_start(params) -> None:
    tr = startup_trace(duration_s=4.0)
    est = Estimator(params, metrics_window_s=1.5)
    block = est.push(tr.t, tr.omega0)
    since, now = est.since_start_metrics(), est.windowed_metrics()
    assert block.theta01_dot_pp[-1] == now.theta01_dot_pp
    # the start-up's peak has left the window: the window forgets, since-start does not
    assert now.theta01_dot_pp < 0.5 * since.theta01_dot_pp
    assert now.n < since.n and est.window.rows == 1500
    est.reset_metrics()
    assert est.window.rows == 0
    with pytest.raises(ValueError, match="no samples"):
        est.windowed_metrics()
    est.push(tr.t[-1] + 1e-3, tr.omega0[-1])
    assert est.windowed_metrics().n == est.since_start_metrics().n == 25  # one interval


def test_time_going_back_starts_a_new_window(params) -> None:
    fr = np.zeros((6, F.NCOL))
    fr[:, F.T] = [0.0, 0.1, 0.2, 0.05, 0.15, 0.25]
    fr[:, F.OMEGA0] = [5.0, 1.0, 1.0, 2.0, 3.0, 2.0]
    out = WindowedMetrics(params.b, 1.0).update(fr)
    assert out[2, 0] == 4.0 and out[3, 8] == 1 and out[5, 0] == 1.0


@pytest.mark.parametrize("bad", [0.0, -1.0, float("nan"), float("inf")])
def test_window_length_validated(params, bad: float) -> None:
    with pytest.raises(ValueError, match="metrics window"):
        Estimator(params, metrics_window_s=bad)


@pytest.mark.parametrize("argv", [["simulate", "--metrics-window", "0"],
                                  ["estimate", "bags/startup_demo", "--out", "x",
                                   "--metrics-window", "-1"],
                                  ["estimate", "bags/startup_demo", "--out", "x",
                                   "--orders-rate-hz", "-2"]])
def test_cli_window_options_checked(capsys: pytest.CaptureFixture[str], argv: list[str]) -> None:
    from powertrain_sim import cli

    assert cli.main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("powertrain-sim: error: ") and "--" in err[0]


def test_simulate_reports_the_last_window(capsys: pytest.CaptureFixture[str]) -> None:
    import json

    from powertrain_sim import cli

    assert cli.main(["simulate", "--json", "--metrics-window", "0.5"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["metrics_window_s"] == 0.5
    last = out["metrics_last_window"]
    assert last["n_samples"] == 25 * 500 and last["theta01_dot_pp_rpm"] < out["theta01_dot_pp_rpm"]
