"""integrate/rk4.py: the generic RK4 step is fourth order, works for any state length, and
the SDOF sweep built on it reproduces its hand-written predecessor."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from powertrain_sim.integrate import rk4


@njit(cache=False)
def _oscillator(t: float, x: tuple[float, float], w: float) -> tuple[float, float]:
    return x[1], -w * w * x[0]


@njit(cache=False)
def _forced_decay(t: float, x: tuple[float, float, float], a: np.ndarray) -> tuple[float, float, float]:
    return -a[0] * x[0], -a[1] * x[1] + math.cos(t), 1.0  # the last component is time itself


@njit(cache=False)
def _run(x: tuple[float, float], w: float, h: float, n: int) -> tuple[float, float]:
    for i in range(n):
        x = rk4.step(_oscillator, i * h, x, h, w)
    return x


@njit(cache=False)
def _run3(x: tuple[float, float, float], a: np.ndarray, h: float, n: int) -> tuple[float, float, float]:
    for i in range(n):
        x = rk4.step(_forced_decay, i * h, x, h, a)
    return x


def test_fourth_order_on_the_harmonic_oscillator() -> None:
    w, t_end = 2.0, 3.0
    errors = []
    for n in (50, 100, 200):
        x = _run((1.0, 0.0), w, t_end / n, n)
        errors.append(math.hypot(x[0] - math.cos(w * t_end), x[1] + w * math.sin(w * t_end)))
    orders = [math.log2(errors[i] / errors[i + 1]) for i in range(2)]
    assert all(3.8 < q < 4.2 for q in orders), orders


def test_three_components_time_dependent_rhs_matches_python() -> None:
    """The compiled tuple arithmetic (generated per length) equals the Python fallback."""
    a = np.array([0.5, 1.5])
    x0 = (1.0, 0.0, 0.0)
    h, n = 0.01, 300
    x = _run3(x0, a, h, n)
    y = x0
    for i in range(n):
        y = rk4.step.py_func(_forced_decay.py_func, i * h, y, h, a)
    assert np.allclose(x, y, rtol=1e-13, atol=1e-15)
    assert math.isclose(x[2], n * h, rel_tol=1e-12)
    assert math.isclose(x[0], math.exp(-0.5 * n * h), rel_tol=1e-9)


def test_sdof_sweep_is_the_hand_written_rk4() -> None:
    """The shared step replaced a loop written out for the SDOF: same arithmetic, so the same
    Emax to the last bits as that loop gave (4.681113142422623, case 1, alpha 0.01)."""
    from powertrain_sim.models.sdof import SdofParams
    from powertrain_sim.study.sdof.sweep import run_sweep

    r = run_sweep(SdofParams(eta=0.1, Tp=0.05, Th=0.1, zeta=0.015), 0.01)
    assert r.Emax == 4.681113142422623
