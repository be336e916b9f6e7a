"""4DOF and 2DOF models: Table 1, equilibrium under drag, and the rhs against its linearisation."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import eig

from powertrain_sim.models import fourdof, twodof
from powertrain_sim.study.vehicle import load_targets

from .conftest import ROOT

TARGETS = load_targets(ROOT / "config" / "table1_targets.yaml")


@pytest.mark.parametrize("stage", ["I", "II_d"])
def test_table1_frequencies_and_shapes(params, stage: str) -> None:
    m = fourdof.modes(params, stage)
    np.testing.assert_allclose(m.frequencies_hz, TARGETS.frequencies_hz[stage], rtol=0.01)
    np.testing.assert_allclose(np.array(m.shapes), np.array(TARGETS.shapes[stage]), atol=0.1)


@pytest.mark.parametrize("stage", fourdof.STAGES)
def test_modes_equal_the_generalised_eigenproblem(params, stage: str) -> None:
    """modes() solves K v = lam M v through numpy (M diagonal, symmetric standard form):
    the same frequencies and shapes as scipy's generalised eigh."""
    from scipy.linalg import eigh

    m, k = fourdof.linear_matrices(params, stage)
    lam, vec = eigh(k, m)
    got = fourdof.modes(params, stage)
    np.testing.assert_allclose(got.frequencies_hz, np.sqrt(lam) / (2 * np.pi), rtol=1e-11)
    shapes = [np.concatenate([[0.0], np.abs(v) / np.abs(v).max()]) for v in vec.T]
    np.testing.assert_allclose(np.array(got.shapes), np.array(shapes), atol=1e-12)


def _jacobian(fun, x0: np.ndarray, h: np.ndarray) -> np.ndarray:
    cols = []
    for j in range(x0.size):
        e = np.zeros_like(x0)
        e[j] = h[j]
        cols.append((fun(x0 + e) - fun(x0 - e)) / (2 * h[j]))
    return np.column_stack(cols)


def test_rhs_linearisation_matches_linear_matrices(params) -> None:
    """Finite-difference Jacobian of the nonlinear rhs (b = 0, no damping, inside stage I,
    flywheel held) has the eigenvalues of linear_matrices: both encode the same equations."""
    p = params.replace(b=0.0, C01=0.0, C12=0.0, C23=0.0, C34=0.0, H_I=0.0, H_II_c=0.0,
                       H_II_d=0.0, Tp=0.0, T_D1=0.0, T_D2=0.0, T_D3=0.0)
    arr = p.as_array()

    def f(x: np.ndarray) -> np.ndarray:
        dx = np.empty(8)
        x = np.ascontiguousarray(x)
        fourdof.rhs(x, 0.0, 0.0, fourdof.mode_of(x, 0.0, 0.0, arr), arr, dx)
        return dx

    x0 = np.zeros(8)
    x0[0] = 0.01  # inside stage I
    jac = _jacobian(f, x0, np.array([1e-6, 1e-7, 1e-9, 1e-9, 1e-3, 1e-3, 1e-3, 1e-3]))
    lam = eig(jac, right=False)
    freqs = np.sort(np.abs(lam.imag))[::2] / (2 * np.pi)
    np.testing.assert_allclose(freqs, fourdof.modes(p, "I").frequencies_hz, rtol=1e-5)


@pytest.mark.parametrize("omega0", [0.0, 80.0, 160.0])
def test_drag_equilibrium_rests_on_nominal_flanks(params, omega0: float) -> None:
    x = fourdof.equilibrium(params, omega0)
    dx = np.empty(8)
    arr = params.as_array()
    fourdof.rhs(x, omega0, 0.0, fourdof.mode_of(x, omega0, 0.0, arr), arr, dx)
    np.testing.assert_allclose(dx[4:], 0.0, atol=1e-8)  # no acceleration
    np.testing.assert_allclose(dx[:4], 0.0, atol=1e-12)  # no relative motion
    assert x[2] > params.b / 2  # headset pair on its + flank
    assert x[3] < -params.b / 2  # unloaded pair on its - flank
    assert x[0] > 0  # damper wound to the drive side by the drag
    if omega0 > 0:
        assert x[6] < 0 < x[7]  # countershaft turns backwards, output gear forwards


def test_reduced_inertia_and_drag_are_kinetic_energy_and_power_equivalent(params) -> None:
    """Eq. (10): rigid gearbox at omega2 = 1 rad/s has kinetic energy I/2 and drag power T_D."""
    w = fourdof.equilibrium(params, 1.0)[4:]
    ke = 0.5 * (params.I1 * w[0] ** 2 + params.I2 * w[1] ** 2 + params.I3 * w[2] ** 2
                + params.I4 * w[3] ** 2)
    assert 2 * ke == pytest.approx(params.I_reduced, rel=1e-9)
    # drag resists each rotation: power = sum |T_Di omega_i|
    power = params.T_D3 * abs(w[1]) + params.T_D2 * abs(w[2]) + params.T_D1 * abs(w[3])
    assert power == pytest.approx(params.T_D_reduced, rel=1e-9)


def test_clutch_mode_of_reduced_model(params) -> None:
    """The 2DOF clutch mode sqrt(K/I) is the 4DOF mode 1: within 1 % with the soft stage I;
    with stage II_d the input shaft's twist (hub 0.93 in Table 1) shows, a few percent."""
    for stage, k, tol in (("I", params.K_I, 0.01), ("II_d", params.K_II_d, 0.05)):
        f2 = np.sqrt(k / params.I_reduced) / (2 * np.pi)
        assert f2 == pytest.approx(fourdof.modes(params, stage).frequencies_hz[0], rel=tol)


def test_twodof_equilibrium(params) -> None:
    x = twodof.equilibrium(params, 50.0)
    dx = np.empty(2)
    arr = params.as_array()
    twodof.rhs(x, 50.0, 0.0, twodof.mode_of(x, 50.0, 0.0, arr), arr, dx)
    np.testing.assert_allclose(dx, 0.0, atol=1e-9)
