"""The real-time stepper: analytic free vibration, the solve_ivp reference, block invariance,
and the divergence guard."""

from __future__ import annotations

import numpy as np
import pytest

from powertrain_sim.bench import accuracy_errors
from powertrain_sim.integrate import Stepper, reference_solution
from powertrain_sim.models import frame as F
from powertrain_sim.paper import STARTUP_WINDOW
from powertrain_sim.signals import startup_trace, transient_metrics


def test_linear_free_vibration_matches_closed_form(params) -> None:
    """2DOF model held in stage I with no friction, preload or drag, flywheel at constant
    speed: the clutch relative angle is a damped oscillator, theta01(t) known exactly."""
    p = params.replace(phi_I_c=10.0, phi_I_d=10.0, H_I=0.0, H_II_c=0.0, H_II_d=0.0, Tp=0.0,
                       T_D1=0.0, T_D2=0.0, T_D3=0.0, C01=0.02)
    w0 = 100.0
    s = Stepper(p, model="2dof", h_max=2e-5)
    s.step(0.0, w0)
    s.set_state([0.05, w0])  # released from theta01 = 0.05 rad at rest relative to the flywheel
    t = np.arange(1, 2001) * 1e-3
    frames = s.step(t, np.full(t.size, w0)).frames
    k, c, i = p.K_I, p.C01, p.I_reduced
    wn, zeta = np.sqrt(k / i), c / (2 * np.sqrt(k * i))
    wd = wn * np.sqrt(1 - zeta**2)
    exact = 0.05 * np.exp(-zeta * wn * t) * (np.cos(wd * t) + zeta * wn / wd * np.sin(wd * t))
    np.testing.assert_allclose(frames[:, F.THETA01], exact, atol=1e-9)
    np.testing.assert_allclose(frames[:, F.THETA0], w0 * t, rtol=1e-10)  # input angle


def test_stepper_matches_reference_on_startup(params) -> None:
    """Issue bar: dtheta01 max/min/pp within 1 %, t_max within 2 ms, rattle within 5 %."""
    tr = startup_trace(duration_s=STARTUP_WINDOW[1])
    ref = transient_metrics(reference_solution(params, tr.t, tr.omega0, rtol=1e-10), params.b)
    got = transient_metrics(Stepper(params).step(tr.t, tr.omega0).frames, params.b)
    err = accuracy_errors(got, ref)
    assert max(err["theta01_dot_max"], err["theta01_dot_min"], err["theta01_dot_pp"]) < 0.01
    assert err["t_max_s"] <= 0.002
    assert max(err["rattle_23"], err["rattle_34"]) < 0.05


def test_twodof_matches_reference(params) -> None:
    tr = startup_trace(duration_s=1.0)
    ref = reference_solution(params, tr.t, tr.omega0, model="2dof", rtol=1e-10)
    got = Stepper(params, model="2dof").step(tr.t, tr.omega0).frames
    w_ref = ref[:, F.OMEGA0] - ref[:, F.OMEGA1]
    w_got = got[:, F.OMEGA0] - got[:, F.OMEGA1]
    assert np.max(np.abs(w_got - w_ref)) < 1e-3 * np.max(np.abs(w_ref))


def test_blocks_give_bit_identical_frames(params) -> None:
    tr = startup_trace(duration_s=0.6)
    whole = Stepper(params).step(tr.t, tr.omega0).frames
    s = Stepper(params)
    rng = np.random.default_rng(1)
    cuts = np.sort(rng.choice(np.arange(1, tr.t.size), size=40, replace=False))
    parts = [s.step(a, b).frames for a, b in zip(np.split(tr.t, cuts), np.split(tr.omega0, cuts),
                                                 strict=True)]
    assert np.array_equal(np.concatenate(parts), whole)


def test_oversampled_frames(params) -> None:
    tr = startup_trace(duration_s=0.2)
    fr = Stepper(params, n_out=5).step(tr.t, tr.omega0).frames
    assert fr.shape[0] == 1 + 5 * (tr.t.size - 1)
    np.testing.assert_allclose(np.diff(fr[:, F.T]), 2e-4, rtol=1e-9)
    np.testing.assert_array_equal(fr[::5, F.T], tr.t)


def test_divergence_is_detected_reset_and_not_published(params) -> None:
    s = Stepper(params)
    t = np.arange(0, 50) * 1e-3
    w = np.full(t.size, 100.0)
    w[20:] = 9000.0  # rad/s: beyond any physical bound, the hub must follow it
    res = s.step(t, w)
    assert res.resets, "divergence not reported"
    assert np.all(np.isfinite(res.frames))
    assert np.all(np.abs(res.frames[:, F.OMEGA1]) <= 5e3)
    bad = {r.t for r in res.resets}
    assert not bad & set(res.frames[:, F.T].tolist())  # frames of a diverged sample dropped
    assert s.reset_count == len(res.resets)


def test_stamps_must_increase(params) -> None:
    s = Stepper(params)
    s.step([0.0, 0.001], [10.0, 10.0])
    with pytest.raises(ValueError, match="increase"):
        s.step([0.0005], [10.0])


def test_substep_respects_stability_bound(params) -> None:
    """The substep is capped where the fastest linear mode turns 1.4 rad a step (RK4's
    stability with margin 2; the exact flow's Taylor series converges fast there)."""
    h = Stepper(params, h_max=1e-3).h_max
    stiff = Stepper(params.replace(K_III=100 * params.K_III), h_max=1e-3).h_max
    assert h < 1e-4 and stiff < h
