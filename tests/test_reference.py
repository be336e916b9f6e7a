"""The exact nonsmooth reference and the event-located stepper against closed-form cases,
and the stepper's model error against the reference on both benchmark inputs."""

from __future__ import annotations

import numpy as np
import pytest

from powertrain_sim.bench.accuracy import errors
from powertrain_sim.integrate import Stepper
from powertrain_sim.integrate.reference import exact_reference
from powertrain_sim.models import frame as F
from powertrain_sim.signals import startup_trace, transient_metrics
from powertrain_sim.signals.inputs import rattle_startup_trace

QUIET = dict(H_I=0.0, H_II_c=0.0, H_II_d=0.0, Tp=0.0, T_D1=0.0, T_D2=0.0, T_D3=0.0, C01=0.0)


def _hold(t: np.ndarray, w: float) -> np.ndarray:
    return np.full(t.size, w)


@pytest.mark.parametrize("method", ["exp", "rk4"])
def test_free_vibration_inside_stage_II(params, method: str) -> None:
    """2DOF, flywheel at constant speed, a constant load of 100 N m, released inside drive
    stage II (no friction): theta01 oscillates about the load's static angle on the
    stage-II line with sqrt(K_II_d / I), never reaching the stage boundaries."""
    p = {**QUIET, "T_D3": 100.0}
    p = params.replace(**p, phi_II_d=10.0)
    w0, t = 100.0, np.arange(0, 501) * 1e-3
    s = Stepper(p, model="2dof", method=method, h_max=2e-5)
    s.step(0.0, w0)
    x_eq = p.phi_I_d + (100.0 - p.K_I * p.phi_I_d) / p.K_II_d
    a = 0.03
    s.set_state([x_eq + a, w0])  # at rest relative to the flywheel
    fr = s.step(t[1:], _hold(t[1:], w0)).frames
    wn = np.sqrt(p.K_II_d / p.I_reduced)
    exact = x_eq + a * np.cos(wn * t[1:])
    assert np.all(fr[:, F.THETA01] > p.phi_I_d)  # never leaves stage II
    np.testing.assert_allclose(fr[:, F.THETA01], exact, atol=1e-9 if method == "exp" else 1e-6)


def test_dead_zone_impact_rebound(params) -> None:
    """Two free gears across an open backlash hit the mesh spring: in the relative coordinate
    delta34 (effective stiffness k = Kg (r_ui^2/I3 + r_uo^2/I4)) the undamped impact sends
    it back with the speed it came in, after half a period pi/sqrt(k) in contact, having
    pressed the flank by v/sqrt(k). Everything else at rest, no drag, no damping."""
    p = params.replace(**QUIET, C23=0.0, C34=0.0, C12=0.0)
    t = np.arange(0, 21) * 1e-4
    s = Stepper(p, h_max=1e-5)
    s.step(0.0, 0.0)
    v = 0.05  # m/s along the line of action, towards the + flank
    x = np.zeros(8)
    x[7] = v / p.r_uo  # output gear spins, countershaft at rest
    s.set_state(x)
    fr = s.step(t[1:], np.zeros(t.size - 1)).frames
    k = p.Kg * (p.r_ui**2 / p.I3 + p.r_uo**2 / p.I4)
    t_off = 0.5 * p.b / v + np.pi / np.sqrt(k)
    rate = p.r_ui * fr[:, F.OMEGA3] + p.r_uo * fr[:, F.OMEGA4]
    after = fr[:, F.T] > t_off + 1e-5
    assert after.sum() > 5 and np.all(np.abs(fr[:, F.DELTA23]) < 0.5 * p.b)  # 2-3 stays open
    np.testing.assert_allclose(rate[after], -v, rtol=1e-9)  # elastic rebound
    ref = exact_reference(p, t, np.zeros(t.size), rtol=1e-12, n_sub=200, x0=x)
    rf = ref.frames[1:]
    rate_ref = p.r_ui * rf[:, F.OMEGA3] + p.r_uo * rf[:, F.OMEGA4]
    np.testing.assert_allclose(rate_ref[after], -v, rtol=1e-8)
    np.testing.assert_allclose(fr[:, F.DELTA34], rf[:, F.DELTA34], atol=1e-12)
    # the deepest press on a fine grid: the analytic v / sqrt(k) beyond the edge
    fine = Stepper(p, h_max=1e-6, n_out=100)
    fine.step(0.0, 0.0)
    fine.set_state(x)
    d = fine.step(t[1:], np.zeros(t.size - 1)).frames[:, F.DELTA34]
    assert d.max() - 0.5 * p.b == pytest.approx(v / np.sqrt(k), rel=1e-4)


def test_stick_slip_of_a_mass_on_a_spring_with_dry_friction(params) -> None:
    """2DOF, flywheel at constant speed, no viscous damping: released from theta01 = A in
    stage I, the hub slides; each half swing loses 2 H/(2 K) of amplitude (Coulomb), and it
    sticks for good at the first reversal inside |theta01| <= H / (2 K)."""
    h = 0.3
    p = params.replace(**{**QUIET, "H_I": h}, phi_I_c=10.0, phi_I_d=10.0)
    k, w0, a = p.K_I, 50.0, 0.01
    s = Stepper(p, model="2dof", h_max=2e-5)
    s.step(0.0, w0)
    s.set_state([a, w0])
    t = np.arange(1, 1001) * 1e-3
    fr = s.step(t, np.full(t.size, w0)).frames
    band = 0.5 * h / k
    n_half = int(np.ceil((a - band) / (2 * band)))
    final = (-1) ** n_half * (a - 2 * band * n_half)
    assert abs(final) <= band
    np.testing.assert_allclose(fr[-1, F.THETA01], final, atol=1e-9)
    assert s.mode[1] == 0  # stuck
    np.testing.assert_array_equal(F.dtheta01(fr[-100:]), 0.0)  # it stays stuck
    ref = exact_reference(p, np.concatenate([[0.0], t]), np.full(t.size + 1, w0),
                          model="2dof", x0=[a, w0])
    np.testing.assert_allclose(ref.frames[1:, F.THETA01], th := fr[:, F.THETA01], atol=1e-9)
    # turning points: the Coulomb staircase of amplitudes
    turns = th[1:-1][(np.diff(th)[:-1] * np.diff(th)[1:] < 0)]
    np.testing.assert_allclose(np.abs(turns[:n_half - 1]),
                               [a - 2 * band * (j + 1) for j in range(n_half - 1)], atol=2e-5)


@pytest.mark.parametrize("name", ["startup", "startup_rattle"])
def test_stepper_model_error_against_exact_reference(params, name: str) -> None:
    """Issue 12's goal on both inputs: trace 1 % rms, extremes 0.5 %, t_max 1 ms, rattle 2 %."""
    tr = startup_trace(duration_s=1.5) if name == "startup" else rattle_startup_trace()
    ref = exact_reference(params, tr.t, tr.omega0, rtol=1e-12, n_sub=100)
    res = Stepper(params).step(tr.t, tr.omega0)
    e = errors(res.frames, transient_metrics(res.frames, params.b, sub=res.sub), ref.frames,
               transient_metrics(ref.frames, params.b, sub=ref.sub))
    assert e["trace_rms"] < 0.01
    assert max(e["theta01_dot_max"], e["theta01_dot_min"], e["theta01_dot_pp"]) < 0.005
    assert e["t_max_s"] <= 0.001
    assert max(e["rattle_23"], e["rattle_34"]) < 0.02


def test_unlocated_switches_first_order(params) -> None:
    """Method "exp_unlocated" (the observer's members): the exact flow with each switch
    taken at the end of its substep. Its trace error is the late switches' (measured 3.2 %
    rms here at 40 us, the located kernel 0.02 %), not the flow's: it falls with the substep."""
    tr = startup_trace(duration_s=1.0)
    ref = F.dtheta01(exact_reference(params, tr.t, tr.omega0, rtol=1e-10, n_sub=25).frames)

    def err(method: str, h: float) -> float:
        w = F.dtheta01(Stepper(params, method=method, h_max=h).step(tr.t, tr.omega0).frames)
        return float(np.sqrt(np.mean((w - ref) ** 2) / np.mean(ref**2)))

    located, late = err("exp", 4e-5), err("exp_unlocated", 4e-5)
    assert located < 0.002 and 10 * located < late < 0.06
    assert err("exp_unlocated", 1e-5) < 0.6 * late


def test_metrics_do_not_depend_on_output_rate(params) -> None:
    """Taken at every substep end: the same max, min, t_max at 1, 5 and 25 frames a sample,
    the rattle to rounding; and a recording's frames at the substep rate give them again."""
    tr = startup_trace(duration_s=1.0)
    got = []
    for n_out in (1, 5, 25):
        res = Stepper(params, n_out=n_out).step(tr.t, tr.omega0)
        got.append(transient_metrics(res.frames, params.b, sub=res.sub))
    inst = transient_metrics(res.frames, params.b)  # the 25 kHz frames alone, as analyze
    for m in (*got[1:], inst):
        assert (m.theta01_dot_max, m.theta01_dot_min, m.t_max, m.n) == (
            got[0].theta01_dot_max, got[0].theta01_dot_min, got[0].t_max, got[0].n)
        assert m.rattle_23 == pytest.approx(got[0].rattle_23, rel=1e-12)
        assert m.rattle_34 == pytest.approx(got[0].rattle_34, rel=1e-12)
    at_samples = transient_metrics(res.frames[::25], params.b)  # the old definition
    assert at_samples.theta01_dot_max < got[0].theta01_dot_max


def test_mesh_damping_choice(params) -> None:
    """'always' (the paper) against 'contact' (ElastoBacklash): the stepper meets the
    reference for each ('always', the configured choice, is the start-up case of
    test_stepper_model_error_against_exact_reference), and the choice changes the response
    more than that. With damping only in contact a pair resting on its flank under drag
    bounces without damping in the gap (a bouncing ball with restitution < 1, impacts
    accumulating): the trace is then sensitive (the reference differs from itself by ~5 % rms
    between rtol 1e-11 and 1e-12), so 'contact' is checked on the window metrics, and its
    rattle fractions only to the reference's own spread: on an AMD EPYC, rattle_34 read
    39.5 % at rtol 1e-11, 43.7 % at 1e-12 and 42.8 % at 1e-10 (the stepper 37.5 %); the
    1-ulp input differences between CPUs (numpy's SIMD sin) move it as much."""
    assert params.mesh_damping == "always"
    tr = startup_trace(duration_s=1.5)
    always = Stepper(params).step(tr.t, tr.omega0)
    p = params.replace(mesh_damping="contact")
    ref = exact_reference(p, tr.t, tr.omega0, rtol=1e-12, n_sub=25)
    res = Stepper(p).step(tr.t, tr.omega0)
    c = transient_metrics(res.frames, p.b, sub=res.sub)
    e = errors(res.frames, c, ref.frames, transient_metrics(ref.frames, p.b, sub=ref.sub))
    assert max(e["theta01_dot_max"], e["theta01_dot_min"], e["theta01_dot_pp"]) < 0.03
    assert max(e["rattle_23"], e["rattle_34"]) < 0.25 and e["t_max_s"] <= 0.001
    a = transient_metrics(always.frames, params.b, sub=always.sub)
    assert c.theta01_dot_max > 1.05 * a.theta01_dot_max
    assert c.loss_fraction_34 > a.loss_fraction_34 + 0.1


def test_jittery_stamps_exact_and_block_invariant(params) -> None:
    """Stamps with +-20 us jitter (a real recording's): the kernel keeps its substep length
    and lets the last substep of each interval take up the rest (one Taylor flow a sample,
    no new exponentials); the trace still meets the exact reference, and any split of the
    input into blocks gives the same bits."""
    tr = startup_trace(duration_s=0.7)
    rng = np.random.default_rng(3)
    t = tr.t + rng.uniform(-2e-5, 2e-5, tr.t.size)
    t[0] = 0.0
    ref = exact_reference(params, t, tr.omega0, rtol=1e-12)
    whole = Stepper(params).step(t, tr.omega0).frames
    w, wr = F.dtheta01(whole), F.dtheta01(ref.frames)
    assert np.sqrt(np.mean((w - wr) ** 2) / np.mean(wr**2)) < 0.01
    s = Stepper(params)
    cuts = np.sort(rng.choice(np.arange(1, t.size), size=30, replace=False))
    parts = [s.step(a, b).frames for a, b in zip(np.split(t, cuts), np.split(tr.omega0, cuts),
                                                 strict=True)]
    assert np.array_equal(np.concatenate(parts), whole)


def test_shipped_rattle_input_is_the_generator() -> None:
    """tests/data/startup_rattle.csv (for ``simulate --input``) holds the benchmark's second
    input: the stamps to the last bit, the speeds to rounding (numpy's sin differs by an ulp
    between CPUs, so the file made on one machine is not the bits of another's)."""
    from pathlib import Path

    from powertrain_sim.signals import load_trace

    csv = load_trace(Path(__file__).parent / "data" / "startup_rattle.csv")
    tr = rattle_startup_trace()
    assert np.array_equal(csv.t, tr.t)
    np.testing.assert_allclose(csv.omega0, tr.omega0, rtol=1e-13, atol=1e-12)


def test_metrics_rate_independent_with_rounded_stamps(params) -> None:
    """Stamps off by up to 0.25 us (a float's ulp at the epoch, as recordings have them):
    the substep grid stays 25 a sample (STAMP_SLACK), so 1 and 25 frames a sample still
    give the same metrics."""
    from powertrain_sim.estimator import Estimator

    tr = startup_trace(duration_s=0.8)
    rng = np.random.default_rng(5)
    t = tr.t + rng.uniform(-2.5e-7, 2.5e-7, tr.t.size)
    got = [Estimator(params, n_out=n).push(t, tr.omega0) for n in (1, 25)]
    m1, m25 = (transient_metrics(b.frames, params.b, sub=b.sub) for b in got)
    assert m1.n == m25.n == 1 + 25 * (t.size - 1)
    assert (m1.theta01_dot_max, m1.theta01_dot_min, m1.t_max) == (
        m25.theta01_dot_max, m25.theta01_dot_min, m25.t_max)
    assert m1.rattle_23 == pytest.approx(m25.rattle_23, rel=1e-12)
