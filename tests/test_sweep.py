"""Sweeps and the Hilbert envelope: convergence of Emax, envelope properties, error paths."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from powertrain_sim.models.sdof import SdofParams
from powertrain_sim.study.sdof.cases import case
from powertrain_sim.study.sdof.spectra import harmonic_ratio
from powertrain_sim.study.sdof.sweep import SweepResult, run_sweep

# Case 1 (every nonlinearity, slow) both ways; Case 10 with the most hysteresis, fastest rate
CONVERGENCE_RUNS = [(c.params, c.alpha) for c in case(1, "both")] + [
    (SdofParams(eta=1.0, Th=0.1, zeta=0.03), a) for a in (0.03, -0.03)]


@pytest.mark.parametrize(("p", "alpha"), CONVERGENCE_RUNS)
def test_emax_converges_in_step_and_smoothing(p: SdofParams, alpha: float) -> None:
    """Halving the RK4 step, or shrinking the smoothing bands 4x (with the step), changes
    Emax by < 0.1 % and Omega_p by less than 0.1 % too."""
    base = run_sweep(p, alpha)
    half = run_sweep(p, alpha, h=base.h / 2, record_every=8)
    sharp = run_sweep(replace(p, eps_theta=p.eps_theta / 4, eps_dtheta=p.eps_dtheta / 4), alpha,
                      h=base.h / 4, record_every=16)
    for other in (half, sharp):
        assert other.Emax == pytest.approx(base.Emax, rel=1e-3)
        assert other.Omega_p == pytest.approx(base.Omega_p, rel=1e-3)


def test_envelope_bounds_the_response_and_defines_emax() -> None:
    p = SdofParams(eta=0.3, Tp=0.05, Th=0.05)
    r = run_sweep(p, 0.005)
    # |theta - theta_m + i H[...]| >= |theta - theta_m|, sample by sample
    assert np.all(r.envelope >= p.theta_m + np.abs(r.theta - p.theta_m) - 1e-12)
    k = int(np.argmax(r.envelope))
    assert r.Emax == r.envelope[k] and r.Omega_p == r.omega[k]
    np.testing.assert_allclose(r.omega, r.omega_start + r.alpha * r.t, rtol=0, atol=1e-12)
    assert r.t[0] > 0 and r.omega[-1] == pytest.approx(1.8)
    assert not r.theta.flags.writeable


def test_linear_slow_sweep_tends_to_the_steady_resonance() -> None:
    """eta = 1, zeta = 0.05: at |alpha| = 1e-4 the peak is within 1 % of the steady-state
    resonance 1 + gamma_a / (2 zeta sqrt(1 - zeta^2)), at Omega near sqrt(1 - 2 zeta^2)."""
    zeta = 0.05
    p = SdofParams(eta=1.0, zeta=zeta)
    steady = 1.0 + p.gamma_a / (2.0 * zeta * np.sqrt(1.0 - zeta**2))
    for alpha in (1e-4, -1e-4):
        r = run_sweep(p, alpha, 0.8 if alpha > 0 else 1.2, 1.2 if alpha > 0 else 0.8)
        assert r.Emax == pytest.approx(steady, rel=0.01)
        assert r.Omega_p == pytest.approx(np.sqrt(1 - 2 * zeta**2), abs=0.03)


def test_directions_and_defaults() -> None:
    p = SdofParams(eta=1.0)
    up, down = run_sweep(p, 0.03), run_sweep(p, -0.03)
    assert (up.omega_start, up.omega_end, up.direction) == (0.25, 1.8, "up")
    assert (down.omega_start, down.omega_end, down.direction) == (1.8, 0.25, "down")
    assert up.Omega_p > 1.0 > down.Omega_p  # the peak lags the sweep
    out = json.loads(json.dumps(up.to_json()))
    assert out["Emax"] == up.Emax and "theta" not in out


@pytest.mark.parametrize("kwargs", [
    {"alpha": 0.0}, {"alpha": float("nan")}, {"alpha": 0.01, "omega_start": 1.5, "omega_end": 1.0},
    {"alpha": -0.01, "omega_start": 1.0, "omega_end": 1.5}, {"alpha": 0.01, "omega_start": -1.0},
    {"alpha": 0.01, "h": 0.0},
])
def test_bad_sweeps_are_refused(kwargs: dict) -> None:
    with pytest.raises(ValueError):
        run_sweep(SdofParams(eta=1.0), **kwargs)


def test_harmonic_ratio_of_a_known_chirp() -> None:
    """theta = 1 + sin(psi) + a sin(2 psi) + b sin(psi / 2): the energy along q = 2 and 1/2
    over that along q = 1 is a^2 + b^2 (the chirp's own amplitudes, no model)."""
    alpha, w0 = 0.005, 0.5
    t = np.arange(1, 60001) * 0.02
    psi = w0 * t + 0.5 * alpha * t * t
    keep = w0 + alpha * t <= 1.6
    t, psi = t[keep], psi[keep]
    for a, b in ((0.0, 0.0), (0.1, 0.0), (0.2, 0.1)):
        theta = 1.0 + np.sin(psi) + a * np.sin(2 * psi) + b * np.sin(0.5 * psi)
        r = SweepResult(t=t, omega=w0 + alpha * t, theta=theta, envelope=theta, Emax=0.0,
                        Omega_p=0.0, params=SdofParams(eta=1.0), alpha=alpha, omega_start=w0,
                        omega_end=1.6, h=0.005)
        assert harmonic_ratio(r, orders=(0.5, 2.0)) == pytest.approx(a * a + b * b, abs=3e-3)
