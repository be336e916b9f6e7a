"""The SDOF model of Eqs. (20)-(23) and its compiled integrator, against independent references."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.signal import fftconvolve

from powertrain_sim.models.sdof import SdofParams, friction, restoring, rhs, spring
from powertrain_sim.study.sdof.sweep import LEAD_PERIODS, run_sweep, steady_state


def closed_form_T(theta: float, dtheta: float, p: SdofParams) -> float:
    """Eqs. (21)-(23) as printed (exact steps and signs)."""
    t1 = theta + (1.0 - p.eta) / 2.0 * (abs(theta - 1.0) - abs(theta + 1.0))
    t2 = p.Tp * (np.sign(theta - 1.0) + np.sign(theta + 1.0)) / 2.0
    t3 = p.Th / 2.0 * np.sign(dtheta)
    return t1 + t2 + t3


def test_restoring_torque_matches_eqs_21_23_away_from_the_smoothing() -> None:
    p = SdofParams(eta=0.3, Tp=0.05, Th=0.1)
    rng = np.random.default_rng(1)
    pv = p.vector()
    checked = 0
    for theta, dtheta in rng.uniform(-4.0, 4.0, size=(400, 2)):
        if min(abs(theta - 1), abs(theta + 1)) < 0.01 or abs(dtheta) < 0.01:
            continue  # inside the smoothing bands (half-width 15/8 eps = 1.9e-3)
        want = closed_form_T(theta, dtheta, p)
        assert restoring(theta, dtheta, pv) == pytest.approx(want, abs=1e-12)
        assert spring(theta, pv) + friction(theta, dtheta, pv) == pytest.approx(want, abs=1e-12)
        checked += 1
    assert checked > 300


def test_params_are_validated() -> None:
    for bad in ({"eta": 0.0}, {"eta": 1.5}, {"eta": 0.5, "gamma_a": 0.0}, {"eta": 0.5, "Th": -1.0},
                {"eta": float("nan")}):
        with pytest.raises(ValueError):
            SdofParams(**bad)


@pytest.mark.parametrize("omega", [0.5, 1.0, 1.5])
def test_linear_steady_state_amplitude_is_exact(omega: float) -> None:
    zeta, ga = 0.015, 0.2
    p = SdofParams(eta=1.0, zeta=zeta, gamma_a=ga)
    t, theta = steady_state(p, omega, periods=2, settle_time=28.0 / zeta)
    # least-squares fit of mean + sin + cos over two whole periods
    a = np.column_stack([np.ones_like(t), np.sin(omega * t), np.cos(omega * t)])
    coef, *_ = np.linalg.lstsq(a, theta, rcond=None)
    exact = ga / math.hypot(1.0 - omega**2, 2.0 * zeta * omega)
    assert math.hypot(coef[1], coef[2]) == pytest.approx(exact, rel=1e-6)
    assert coef[0] == pytest.approx(p.theta_m, abs=1e-7)


def test_sweep_integrator_matches_solve_ivp_with_all_nonlinearities() -> None:
    """Case 1 parameters; the lead-in (20 periods at omega_start) and a short sweep. The
    default step is within 3e-4 of the amplitude, and halving it gains RK4's order."""
    p = SdofParams(eta=0.1, Tp=0.05, Th=0.1, zeta=0.015)
    w0, w1, alpha = 0.8, 1.2, 0.01
    lead = LEAD_PERIODS * 2.0 * math.pi / w0
    pv = p.vector()

    def f(s: float, x: np.ndarray) -> np.ndarray:
        psi = w0 * s + 0.5 * alpha * s * s if s > 0 else w0 * s
        dx = np.empty(2)
        rhs(x, psi, pv, dx)
        return dx

    errors = []
    for r in (run_sweep(p, alpha, w0, w1, settle_time=0.0),
              run_sweep(p, alpha, w0, w1, settle_time=0.0, h=0.005, record_every=8)):
        ref = solve_ivp(f, (-lead, r.t[-1]), [p.theta_m, 0.0], method="DOP853", rtol=1e-10,
                        atol=1e-12, t_eval=r.t[::10], max_step=0.05)
        assert ref.success
        errors.append(np.max(np.abs(ref.y[0] - r.theta[::10])) / np.max(np.abs(r.theta - 1.0)))
    assert errors[0] < 3e-4
    assert errors[1] < errors[0] / 8.0


def test_linear_sweep_matches_the_duhamel_integral() -> None:
    """eta = 1, no preload/hysteresis: theta - 1 is the impulse response convolved with the
    chirp, lead-in included (the run starts at rest in the static equilibrium)."""
    zeta, ga, w0, alpha = 0.03, 0.2, 0.25, 0.01
    p = SdofParams(eta=1.0, zeta=zeta, gamma_a=ga)
    n_lead = 60
    r = run_sweep(p, alpha, settle_time=(n_lead - 0.5) * 2.0 * math.pi / w0)
    lead = n_lead * 2.0 * math.pi / w0
    dt = 2e-3
    s = -lead + dt * np.arange(math.ceil((lead + r.t[-1]) / dt) + 1)
    psi = np.where(s > 0, w0 * s + 0.5 * alpha * s * s, w0 * s)
    wd = math.sqrt(1.0 - zeta**2)
    tau = dt * np.arange(s.size)
    impulse = np.exp(-zeta * tau) * np.sin(wd * tau) / wd
    x = dt * fftconvolve(ga * np.sin(psi), impulse)[: s.size]  # trapezoid: impulse(0) = 0
    ref = np.interp(r.t, s, x) + p.theta_m
    assert np.max(np.abs(ref - r.theta)) < 2e-5 * np.max(np.abs(x))
