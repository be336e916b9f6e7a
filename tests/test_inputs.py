"""Synthetic flywheel traces: the shape the paper describes, and the CSV reader."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from powertrain_sim.signals import load_trace, shutdown_trace, startup_trace
from powertrain_sim.signals.inputs import RPM


def _mean_rpm(tr, t0: float, t1: float) -> float:
    sel = (tr.t >= t0) & (tr.t <= t1)
    return float(np.mean(tr.omega0[sel]) / RPM)


def test_startup_shape() -> None:
    tr = startup_trace()
    assert tr.rate_hz == pytest.approx(1000.0)
    assert tr.omega0[0] == 0.0 and np.all(tr.omega0 >= 0)
    assert _mean_rpm(tr, 0.1, 0.2) == pytest.approx(250, rel=0.1)  # cranking
    assert _mean_rpm(tr, 1.0, 1.5) == pytest.approx(1600, rel=0.02)  # ~1600 rpm within 1 s
    assert _mean_rpm(tr, 1.6, 1.8) < 1500  # falls from 1.5 s
    assert _mean_rpm(tr, 3.5, 4.0) == pytest.approx(750, rel=0.05)  # towards idle


def test_firing_orders_2_4_6_at_idle() -> None:
    """At a steady 750 rpm idle the ripple lines sit at 2, 4, 6 x 12.5 Hz."""
    tr = startup_trace(duration_s=12.0, rate_hz=2000.0)
    sel = tr.t >= 8.0  # settled idle, 4 s
    w = tr.omega0[sel] - np.mean(tr.omega0[sel])
    spec = np.abs(np.fft.rfft(w * np.hanning(w.size)))
    f = np.fft.rfftfreq(w.size, 1 / 2000.0)
    peaks = sorted(f[np.argsort(spec)[-40:]])
    rev_hz = 750.0 / 60.0
    for order in (2, 4, 6):
        assert any(abs(p - order * rev_hz) < 0.5 for p in peaks), order
    assert spec[np.argmin(abs(f - 2 * rev_hz))] > spec[np.argmin(abs(f - 4 * rev_hz))]


def test_sample_rate_parameter_and_shutdown() -> None:
    assert startup_trace(rate_hz=250.0, duration_s=2.0).t.size == 501
    sd = shutdown_trace()
    assert np.all(sd.omega0 >= 0) and sd.omega0[-1] == 0.0
    assert _mean_rpm(sd, 0.0, 0.4) == pytest.approx(750, rel=0.05)


def test_csv_round_trip_and_errors(tmp_path: Path) -> None:
    tr = startup_trace(duration_s=0.5)
    path = tmp_path / "fly.csv"
    path.write_text("t_s,omega0_rpm\n" + "\n".join(f"{float(a)!r},{float(b / RPM)!r}" for a, b in
                                                   zip(tr.t, tr.omega0, strict=True)))
    back = load_trace(path)
    np.testing.assert_allclose(back.omega0, tr.omega0, rtol=1e-12)
    bad = tmp_path / "bad.csv"
    for text, words in [("time,speed\n0,1\n", "header"), ("t_s,omega0_rad_s\n0,x\n", "two numbers"),
                        ("t_s,omega0_rad_s\n0,1\n", "at least two")]:
        bad.write_text(text)
        with pytest.raises(ValueError, match=words):
            load_trace(bad)
    with pytest.raises(ValueError, match="cannot read"):
        load_trace(tmp_path / "missing.csv")
