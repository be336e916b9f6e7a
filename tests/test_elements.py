"""Each nonlinearity alone: its regions, slopes, continuity, and the smoothing's extent."""

from __future__ import annotations

import numpy as np
import pytest

from powertrain_sim.elements import (
    contact_loss,
    damper_stage,
    hysteresis_torque,
    mesh_force,
    smooth_sign,
    smooth_step,
    spring_torque,
)
from powertrain_sim.elements.smoothing import HALF_WIDTH

D = dict(K_I=90.0, K_II_c=900.0, K_II_d=1800.0, K_III=3.6e4,
         phi_I_c=0.035, phi_I_d=0.06, phi_II_c=0.07, phi_II_d=0.14)


def ts(theta: float, Tp: float = 5.0, eps: float = 1e-3) -> float:
    d = D
    return spring_torque(theta, d["K_I"], d["K_II_c"], d["K_II_d"], d["K_III"], d["phi_I_c"],
                         d["phi_I_d"], d["phi_II_c"], d["phi_II_d"], Tp, eps)


def expected_spring(theta: float, Tp: float) -> float:
    """Table of Eq. (1) written region by region (independent of the ramp form)."""
    d = D
    if -d["phi_I_c"] <= theta <= d["phi_I_d"]:
        return d["K_I"] * theta
    if theta > 0:
        t2 = d["K_I"] * d["phi_I_d"] + Tp
        if theta <= d["phi_I_d"] + d["phi_II_d"]:
            return t2 + d["K_II_d"] * (theta - d["phi_I_d"])
        t3 = t2 + d["K_II_d"] * d["phi_II_d"]
        return t3 + d["K_III"] * (theta - d["phi_I_d"] - d["phi_II_d"])
    t2 = -d["K_I"] * d["phi_I_c"] - Tp
    if theta >= -d["phi_I_c"] - d["phi_II_c"]:
        return t2 + d["K_II_c"] * (theta + d["phi_I_c"])
    return t2 - d["K_II_c"] * d["phi_II_c"] + d["K_III"] * (theta + d["phi_I_c"] + d["phi_II_c"])


@pytest.mark.parametrize("theta", [-0.3, -0.15, -0.09, -0.02, 0.0, 0.03, 0.1, 0.19, 0.25, 0.5])
def test_spring_regions_exact_away_from_boundaries(theta: float) -> None:
    assert ts(theta) == pytest.approx(expected_spring(theta, 5.0), rel=1e-12, abs=1e-12)


def test_spring_slopes_by_stage() -> None:
    h = 1e-6
    for theta, k in [(0.01, D["K_I"]), (0.1, D["K_II_d"]), (0.3, D["K_III"]),
                     (-0.01, D["K_I"]), (-0.07, D["K_II_c"]), (-0.2, D["K_III"])]:
        slope = (ts(theta + h) - ts(theta - h)) / (2 * h)
        assert slope == pytest.approx(k, rel=1e-6)


def test_piecewise_linear_part_is_continuous_without_preload() -> None:
    for edge in (D["phi_I_d"], D["phi_I_d"] + D["phi_II_d"], -D["phi_I_c"],
                 -D["phi_I_c"] - D["phi_II_c"]):
        jump = ts(edge + 1e-12, Tp=0.0) - ts(edge - 1e-12, Tp=0.0)
        assert abs(jump) < 1e-7


def test_preload_jump_and_its_smoothing_extent() -> None:
    eps, Tp = 1e-3, 5.0
    w = HALF_WIDTH * eps
    up = D["phi_I_d"]
    jump = ts(up + w, Tp, eps) - ts(up - w, Tp, eps)
    assert jump == pytest.approx(Tp + D["K_I"] * w + D["K_II_d"] * w)
    # just outside the smoothing band the law is the exact one
    for theta in (up - 1.001 * w, up + 1.001 * w, -D["phi_I_c"] - 1.001 * w):
        assert ts(theta, Tp, eps) == pytest.approx(expected_spring(theta, Tp), rel=1e-13)
    # halfway at the boundary itself, monotone across it
    assert ts(up, Tp, eps) == pytest.approx(D["K_I"] * up + Tp / 2)
    grid = np.linspace(up - 2 * w, up + 2 * w, 101)
    assert np.all(np.diff([ts(x, Tp, eps) for x in grid]) > 0)
    # exact law with eps = 0: a true jump
    assert ts(up + 1e-12, Tp, 0.0) - ts(up - 1e-12, Tp, 0.0) == pytest.approx(Tp)


def test_smoothing_functions() -> None:
    eps = 0.05
    assert smooth_step(0.0, eps) == 0.5 and smooth_sign(0.0, eps) == 0.0
    assert smooth_step(HALF_WIDTH * eps, eps) == 1.0 and smooth_sign(-HALF_WIDTH * eps, eps) == -1.0
    h = 1e-7  # same slope at the centre as tanh(x / eps)
    slope = (smooth_sign(h, eps) - smooth_sign(-h, eps)) / (2 * h)
    assert slope == pytest.approx(1 / eps, rel=1e-6)
    assert smooth_step(0.3, 0.0) == 1.0 and smooth_step(-0.3, 0.0) == 0.0
    xs = np.linspace(-2 * eps, 2 * eps, 201)
    vals = np.array([smooth_step(x, eps) for x in xs])
    assert np.all(np.diff(vals) >= 0) and np.all((vals >= 0) & (vals <= 1))


@pytest.mark.parametrize(
    ("theta", "h"),
    [(0.0, 0.3), (0.05, 0.3), (-0.03, 0.3), (0.1, 8.0), (0.4, 8.0), (-0.06, 4.0), (-0.4, 4.0)],
)
def test_hysteresis_height_by_stage(theta: float, h: float) -> None:
    args = (D["phi_I_c"], D["phi_I_d"], 0.3, 4.0, 8.0, 1e-3, 0.05)
    assert hysteresis_torque(theta, 2.0, *args) == pytest.approx(h / 2)
    assert hysteresis_torque(theta, -2.0, *args) == pytest.approx(-h / 2)
    assert abs(hysteresis_torque(theta, 0.0, *args)) == 0.0


def test_damper_stage_index() -> None:
    got = [damper_stage(t, D["phi_I_c"], D["phi_I_d"], D["phi_II_c"], D["phi_II_d"])
           for t in (0.01, 0.1, 0.3, -0.01, -0.05, -0.2)]
    assert got == [1, 2, 3, -1, -2, -3]


def test_mesh_dead_zone() -> None:
    kg, b = 2e8, 1e-4
    assert mesh_force(0.0, kg, b) == 0.0
    assert mesh_force(0.49e-4, kg, b) == 0.0 and mesh_force(-0.49e-4, kg, b) == 0.0
    assert mesh_force(1e-4, kg, b) == pytest.approx(kg * 0.5e-4)
    assert mesh_force(-1e-4, kg, b) == pytest.approx(-kg * 0.5e-4)
    for edge in (b / 2, -b / 2):  # continuous
        assert abs(mesh_force(edge + 1e-15, kg, b) - mesh_force(edge - 1e-15, kg, b)) < 1e-6
    assert mesh_force(1e-5, kg, 0.0) == pytest.approx(kg * 1e-5)  # b = 0: linear spring


def test_contact_loss_per_flank() -> None:
    b = 1e-4
    d = np.array([0.6e-4, 0.5e-4, 0.2e-4, -0.5e-4, -0.6e-4])
    np.testing.assert_allclose(contact_loss(d, +1.0, b), [0, 0, -0.3e-4, -1.0e-4, -1.1e-4])
    np.testing.assert_allclose(contact_loss(d, -1.0, b), [1.1e-4, 1.0e-4, 0.7e-4, 0, 0])
