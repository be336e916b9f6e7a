"""Harmonic balance of the SDOF model (study/sdof/hbm.py, hbm_sweep.py) and the hbm command."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from powertrain_sim.elements.smoothing import smooth_step, smooth_step_slope
from powertrain_sim.models.sdof import SdofParams, restoring, restoring_slopes, rhs
from powertrain_sim.study.sdof.cases import case
from powertrain_sim.study.sdof.hbm import (
    Balance,
    HbmError,
    HbmOptions,
    continuation,
    natural_continuation,
    on_sweep_path,
    solve,
)
from powertrain_sim.study.sdof.hbm_sweep import compare

FAST = HbmOptions(n_max=8, n_points=1024, eps_theta=0.02, eps_dtheta=0.02)
CASE6 = SdofParams(eta=0.3, zeta=0.015)  # Table 3 Case 6: piecewise stiffness, folds


def _linear_exact(w: float, zeta: float, ga: float) -> complex:
    """theta - 1 = Im(ga e^{i w t} / (1 - w^2 + 2 i zeta w)): the linear oscillator's steady state."""
    return ga / complex(1.0 - w * w, 2.0 * zeta * w)


@pytest.mark.parametrize("w", [0.3, 0.9, 0.99, 1.0, 1.02, 1.7])
def test_linear_oscillator_exact(w: float) -> None:
    p = SdofParams(eta=1.0, zeta=0.015)
    q = solve(p, w, HbmOptions(n_max=4, n_points=64))
    z = _linear_exact(w, 0.015, 0.2)
    assert q.envelope == pytest.approx(1.0 + abs(z), abs=1e-6)
    assert q.coefficients[:3] == pytest.approx((1.0, z.real, z.imag), abs=1e-9)  # a1 sin + b1 cos
    assert max(q.amplitudes[1:]) < 1e-9


def test_linear_branch_exact_at_every_point() -> None:
    p = SdofParams(eta=1.0, zeta=0.03)
    b = continuation(p, 0.3, 1.7, HbmOptions(n_max=2, n_points=32))
    assert b.folds == () and b.omega[-1] >= 1.7
    exact = np.array([1.0 + abs(_linear_exact(w, 0.03, 0.2)) for w in b.omega])
    assert np.max(np.abs(b.envelope - exact)) < 1e-6


def test_smooth_step_slope_is_its_derivative() -> None:
    eps, h = 0.01, 1e-7
    for x in np.linspace(-0.03, 0.03, 61):
        fd = (smooth_step(x + h, eps) - smooth_step(x - h, eps)) / (2 * h)
        assert smooth_step_slope(x, eps) == pytest.approx(fd, abs=1e-5)


def test_restoring_slopes_are_its_derivatives() -> None:
    p = SdofParams(eta=0.1, Tp=0.05, Th=0.1, eps_theta=0.05, eps_dtheta=0.05).vector()
    rng = np.random.default_rng(1)
    h = 1e-7
    for th, om in zip(rng.uniform(-2.5, 2.5, 200), rng.uniform(-0.3, 0.3, 200), strict=True):
        k, c = restoring_slopes(th, om, p)
        assert k == pytest.approx((restoring(th + h, om, p) - restoring(th - h, om, p)) / (2 * h),
                                  abs=1e-5)
        assert c == pytest.approx((restoring(th, om + h, p) - restoring(th, om - h, p)) / (2 * h),
                                  abs=1e-5)


def test_analytic_jacobian_equals_finite_differences() -> None:
    # Case 1's three nonlinearities; coefficients that cross both stage boundaries and v = 0
    p = SdofParams(eta=0.1, Tp=0.05, Th=0.1, zeta=0.015)
    bal = Balance(p, HbmOptions(n_max=5, n_points=512, eps_theta=0.05, eps_dtheta=0.05))
    rng = np.random.default_rng(0)
    coef = np.concatenate([[0.8], rng.normal(0.0, 0.6, bal.size - 1) / np.repeat(np.arange(1, 6), 2)])
    w, h = 0.7, 1e-6
    _, jac, d_omega = bal.jacobian(coef, w)
    fd = np.empty_like(jac)
    for i in range(bal.size):
        e = np.zeros(bal.size)
        e[i] = h
        fd[:, i] = (bal.residual(coef + e, w) - bal.residual(coef - e, w)) / (2 * h)
    fd_w = (bal.residual(coef, w + h) - bal.residual(coef, w - h)) / (2 * h)
    assert np.max(np.abs(jac - fd)) < 1e-6 * np.max(np.abs(jac))
    assert np.max(np.abs(d_omega - fd_w)) < 1e-6 * np.max(np.abs(d_omega))


def test_arclength_passes_the_fold_natural_continuation_does_not() -> None:
    b = continuation(CASE6, 0.7, 1.1, FAST)
    w, dw = b.omega, np.diff(b.omega)
    assert len(b.folds) >= 2  # the S of a hardening resonance: forward, back, forward again
    assert np.any(dw < 0) and w[-1] >= 1.1  # it went back in Omega and came out at the end
    assert max(q.residual for q in b.points) < FAST.tol
    steps = np.linalg.norm(np.diff([(*q.coefficients, q.omega) for q in b.points], axis=0), axis=1)
    assert steps.max() < 1.05 * FAST.ds_max  # one connected curve (chord ~ ds): no jumps
    fold_hi = max(f.omega for f in b.folds)
    # natural continuation in Omega from below the folds climbs the upper branch (the same
    # solutions as the arclength run-up path) ...
    omegas = np.arange(0.75, 1.0, 0.005)
    below = omegas[omegas < fold_hi]
    nat = [q.envelope for q in natural_continuation(CASE6, below, FAST)]
    path = [q.envelope for q in on_sweep_path(CASE6, b, below, "up", FAST)]
    assert np.max(np.abs(np.subtract(nat, path))) < 1e-8
    # ... and past the fold Newton either fails or drops to the lower branch with a jump in E
    try:
        e = np.array([q.envelope for q in natural_continuation(CASE6, omegas, FAST)])
    except HbmError as exc:
        assert exc.omega > fold_hi
        return
    k = int(np.argmax(np.abs(np.diff(e))))
    assert e[k] - e[k + 1] > 2.0 and omegas[k] <= fold_hi <= omegas[k + 1]


def test_sweep_paths_differ_between_the_folds_and_are_true_periodic_orbits() -> None:
    opts = HbmOptions(n_max=8, n_points=2048, eps_theta=0.02, eps_dtheta=0.02)
    b = continuation(CASE6, 0.7, 1.1, opts)
    lo, hi = sorted(f.omega for f in b.folds)[0], max(f.omega for f in b.folds)
    w = 0.5 * (lo + hi)
    (up,), (down,) = (on_sweep_path(CASE6, b, [w], d, opts) for d in ("up", "down"))
    assert up.envelope > down.envelope + 1.0  # direction-dependent envelope, Fig. 12
    # each is a periodic orbit of the ODE: integrate 40 periods from the HBM state, compare
    bal = Balance(CASE6, opts)
    pv, period = bal.params.vector(), 2 * np.pi / w
    dx = np.empty(2)

    def f(t: float, x: np.ndarray) -> np.ndarray:
        rhs(x, w * t, pv, dx)
        return dx.copy()

    for q in (up, down):
        c = np.array(q.coefficients)
        x0 = [(bal.xi @ c)[0], w * (bal.xi_lam @ c)[0]]
        t_last = 40 * period + period * np.arange(opts.n_points) / opts.n_points
        sol = solve_ivp(f, (0, t_last[-1]), x0, t_eval=t_last, rtol=1e-10, atol=1e-12,
                        max_step=period / 40)
        ode = bal.xi_pinv @ sol.y[0]
        assert np.max(np.abs(ode - c)) < 2e-3 * np.max(np.abs(c))  # stable, same orbit


def test_hbm_is_the_slow_limit_of_the_sweep() -> None:
    """Case 9 (hysteresis): the gap to the numerical sweep closes as |alpha| -> 0."""
    (run,) = [r for r in case(9) if r.direction == "up"]
    opts = HbmOptions(n_max=5, n_points=4096, eps_theta=0.005, eps_dtheta=0.005)
    fast, slow = (compare(run, 9, opts, alpha=a) for a in (1e-3, 1e-4))
    assert slow.max_rel_diff_hilbert < 0.05 < fast.max_rel_diff_hilbert
    assert fast.max_rel_diff_hilbert > 3 * slow.max_rel_diff_hilbert
    assert slow.Emax_hbm_hilbert == pytest.approx(slow.Emax_sweep, rel=0.01)
    assert abs(slow.Omega_p_hbm_hilbert - slow.Omega_p_sweep) < 0.01


def test_options_validated() -> None:
    with pytest.raises(ValueError, match="n_points"):
        HbmOptions(n_max=8, n_points=16)
    with pytest.raises(ValueError, match="tol"):
        HbmOptions(tol=0.0)


def _cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "powertrain_sim", "hbm", *args],
                          capture_output=True, text=True, timeout=300)


def test_cli_json_linear() -> None:
    r = _cli("--eta", "1", "--zeta", "0.03", "--omega", "0.8", "--points", "64", "--n-max", "3",
             "--json")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["points"][0]["E"] == pytest.approx(1 + abs(_linear_exact(0.8, 0.03, 0.2)), abs=1e-6)


@pytest.mark.parametrize("args, message", [
    (("--case", "6", "--eta", "0.3"), "drop --eta"),
    (("--omega", "1", "--steps", "3"), "not with --omega"),
    (("--omega-range", "0.5", "1", "--steps", "1"), "must be >= 2"),
    (("--eta", "2", "--omega", "1"), "eta = 2.0"),
    (("--n-max", "0", "--omega", "1"), "n_max = 0"),
    (("--case", "99"), "case 99"),
    (("--fig12", "out", "--case", "6"), "--fig12 runs Cases 6-9"),
])
def test_cli_errors(args: tuple[str, ...], message: str) -> None:
    r = _cli(*args)
    assert r.returncode == 2 and r.stdout == ""
    assert r.stderr.startswith("powertrain-sim: error: ") and message in r.stderr
    assert "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1


def test_analysis_modules_do_not_import_matplotlib() -> None:
    code = ("import sys, powertrain_sim.study.sdof.hbm, powertrain_sim.study.sdof.hbm_sweep; "
            "print('matplotlib' in sys.modules)")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and r.stdout.strip() == "False", r.stderr
