"""Frequency sweeps of the dimensionless SDOF model and their Hilbert envelope (Sec. 7).

The excitation of Eq. (20) is gamma_a sin(psi(t)) with psi = Omega0 t + alpha t^2 / 2 (zero
phase), so the instantaneous excitation frequency is Omega(t) = Omega0 + alpha t. A run:

1. settle: from the static equilibrium theta = theta_m = 1 at rest, excite at the constant
   frequency Omega0 for ``settle_time`` (whole periods) until the free transient has died
   (exp(-zeta t) < 1e-6 by default); this part is not counted in the sweep;
2. sweep: Omega0 -> Omega_end at rate alpha (t = 0 at the start of the sweep);
3. pad: a few periods at the frozen end frequency, only so that the Hilbert transform's
   edge effect falls outside the sweep (trimmed again, like the settled lead-in).

Envelope E(t) = theta_m + |H[theta - theta_m]| (scipy.signal.hilbert, analytic signal);
Emax = max E over the sweep, Omega_p = Omega(t) at that maximum.

The integrator is classical RK4 at a fixed step (``integrate.rk4.step``, compiled with
numba for this rhs), with the exact phase at every stage; ``tests/test_sweep.py`` checks
it against scipy's solve_ivp and shows that halving the step or the smoothing scales changes Emax by < 0.1 %.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.signal import hilbert

from ..._jit import njit
from ...integrate import rk4
from ...models.sdof import SdofParams, acceleration

#: Default sweep ends (run-up; a run-down swaps them).
OMEGA_LOW, OMEGA_HIGH = 0.25, 1.8
#: Default RK4 step: 2 pi / (STEPS_PER_PERIOD Omega) at the highest frequency of the run,
#: capped at H_MAX (the smoothed friction and preload need no smaller step at the defaults).
STEPS_PER_PERIOD, H_MAX = 400, 0.01
RECORD_EVERY = 4  # samples kept: every 4th step (>= 100 per excitation period)
PAD_PERIODS, LEAD_PERIODS = 20, 20  # frozen-frequency periods either side, for the Hilbert edge


@dataclass(frozen=True)
class SweepResult:
    """One sweep: samples (settling excluded, arrays read-only) and its envelope metrics."""

    t: np.ndarray  # dimensionless time from the start of the sweep
    omega: np.ndarray  # instantaneous excitation frequency Omega0 + alpha t
    theta: np.ndarray  # response
    envelope: np.ndarray  # E(t) = theta_m + |H[theta - theta_m]|
    Emax: float
    Omega_p: float
    params: SdofParams
    alpha: float
    omega_start: float
    omega_end: float
    h: float  # RK4 step used

    @property
    def direction(self) -> str:
        return "up" if self.alpha > 0 else "down"

    def to_json(self) -> dict[str, Any]:
        p = self.params
        return {"Emax": self.Emax, "Omega_p": self.Omega_p, "direction": self.direction,
                "eta": p.eta, "Tp": p.Tp, "Th": p.Th, "gamma_a": p.gamma_a, "zeta": p.zeta,
                "alpha": self.alpha, "omega_start": self.omega_start,
                "omega_end": self.omega_end, "h": self.h}


@njit(cache=True, inline="always", error_model="numpy")
def _chirp_rhs(s: float, x: tuple[float, float], args: tuple) -> tuple[float, float]:
    """Eq. (20) at segment time s, phase psi(s) = psi0 + omega0 s + alpha s^2 / 2."""
    p, psi0, omega0, alpha = args
    return x[1], acceleration(x[0], x[1], psi0 + s * (omega0 + 0.5 * alpha * s), p)


@njit(cache=True, error_model="numpy")
def _integrate(x: np.ndarray, p: np.ndarray, psi0: float, omega0: float, alpha: float,
               h: float, n_steps: int, every: int, out: np.ndarray) -> float:
    """RK4 over n_steps with psi(s) = psi0 + omega0 s + alpha s^2 / 2, s the segment time.

    ``x`` (theta, theta') is advanced in place; out[k] = theta after step (k + 1) * every.
    Returns the phase at the end of the segment.
    """
    args = (p, psi0, omega0, alpha)
    y: tuple[float, ...] = (x[0], x[1])  # rk4.step returns a State
    for i in range(n_steps):
        y = rk4.step(_chirp_rhs, i * h, y, h, args)
        if (i + 1) % every == 0:
            out[(i + 1) // every - 1] = y[0]
    x[0], x[1] = y
    s = n_steps * h
    return psi0 + s * (omega0 + 0.5 * alpha * s)


def default_ends(alpha: float) -> tuple[float, float]:
    """Run-up (alpha > 0) 0.25 -> 1.8, run-down (alpha < 0) 1.8 -> 0.25."""
    return (OMEGA_LOW, OMEGA_HIGH) if alpha > 0 else (OMEGA_HIGH, OMEGA_LOW)


def _segment(x: np.ndarray, pv: np.ndarray, h: float, every: int, psi0: float, omega: float,
             rate: float, duration: float) -> tuple[np.ndarray, float]:
    """Advance x over ``duration``; the step shrinks (< 1 %) to end exactly on it."""
    n = math.ceil(duration / (h * every)) * every
    out = np.empty(n // every)
    return out, _integrate(x, pv, psi0, omega, rate, duration / n, n, every, out)


def default_settle_time(p: SdofParams) -> float:
    """Lead-in long enough for the free transient to fall below exp(-14) ~ 1e-6."""
    return 14.0 / max(p.zeta, 0.01)


def _settle_periods(p: SdofParams, omega: float, settle_time: float | None) -> int:
    """Whole periods of the lead-in (default ``default_settle_time``), >= LEAD_PERIODS."""
    if settle_time is None:
        settle_time = default_settle_time(p)
    return max(LEAD_PERIODS, math.ceil(settle_time * omega / (2.0 * math.pi)))


def _check_step(h: float, record_every: int) -> None:
    if not (h > 0 and record_every >= 1):
        raise ValueError("h must be > 0 and record_every >= 1")


def steady_state(p: SdofParams, omega: float, periods: int = 1, *, h: float | None = None,
                 settle_time: float | None = None,
                 record_every: int = RECORD_EVERY) -> tuple[np.ndarray, np.ndarray]:
    """Settled response at the constant frequency omega: (t, theta) over the last ``periods``
    periods (t from the end of the settling, excitation gamma_a sin(omega t) from t = 0)."""
    if not (omega > 0 and math.isfinite(omega)):
        raise ValueError(f"omega = {omega}: must be finite and > 0")
    h = min(H_MAX, 2.0 * math.pi / (STEPS_PER_PERIOD * omega)) if h is None else h
    _check_step(h, record_every)
    x = np.array([p.theta_m, 0.0])
    period = 2.0 * math.pi / omega
    _segment(x, p.vector(), h, record_every, 0.0, omega, 0.0,
             _settle_periods(p, omega, settle_time) * period)
    theta, _ = _segment(x, p.vector(), h, record_every, 0.0, omega, 0.0, periods * period)
    return np.linspace(0.0, periods * period, theta.size + 1)[1:], theta


def run_sweep(p: SdofParams, alpha: float, omega_start: float | None = None,
              omega_end: float | None = None, *, h: float | None = None,
              settle_time: float | None = None, record_every: int = RECORD_EVERY) -> SweepResult:
    """Sweep the SDOF model from omega_start to omega_end at rate alpha (see module doc).

    Accuracy options: ``h`` the RK4 step (default: see STEPS_PER_PERIOD), ``settle_time``
    the constant-frequency lead-in (default 14 / max(zeta, 0.01), rounded up to whole
    periods, at least LEAD_PERIODS), ``record_every``.
    """
    if not (math.isfinite(alpha) and alpha != 0.0):
        raise ValueError(f"alpha = {alpha}: must be finite and non-zero (> 0 run-up, < 0 run-down)")
    lo, hi = default_ends(alpha)
    w0 = lo if omega_start is None else float(omega_start)
    w1 = hi if omega_end is None else float(omega_end)
    if not (w0 > 0 and w1 > 0 and math.isfinite(w0) and math.isfinite(w1)):
        raise ValueError(f"omega_start = {w0}, omega_end = {w1}: must be finite and > 0")
    if (w1 - w0) * alpha <= 0:
        raise ValueError(f"alpha = {alpha} cannot sweep from {w0} to {w1} "
                         "(run-up needs omega_end > omega_start, run-down the reverse)")
    if h is None:
        h = min(H_MAX, 2.0 * math.pi / (STEPS_PER_PERIOD * max(w0, w1)))
    _check_step(h, record_every)
    pv = p.vector()
    x = np.array([p.theta_m, 0.0])
    # settle for whole periods, so that the sweep starts at phase 0 (mod 2 pi)
    n_settle = _settle_periods(p, w0, settle_time)
    lead, _ = _segment(x, pv, h, record_every, 0.0, w0, 0.0, n_settle * 2.0 * math.pi / w0)
    sweep_time = (w1 - w0) / alpha
    theta, psi = _segment(x, pv, h, record_every, 0.0, w0, alpha, sweep_time)
    pad, _ = _segment(x, pv, h, record_every, psi, w1, 0.0, PAD_PERIODS * 2.0 * math.pi / w1)

    n_lead = min(lead.size, math.ceil(lead.size * LEAD_PERIODS / n_settle))
    full = np.concatenate([lead[lead.size - n_lead:], theta, pad]) - p.theta_m
    env = p.theta_m + np.abs(hilbert(full))[n_lead:n_lead + theta.size]
    t = np.linspace(0.0, sweep_time, theta.size + 1)[1:]
    omega = w0 + alpha * t
    k = int(np.argmax(env))
    for a in (t, omega, theta, env):
        a.flags.writeable = False
    return SweepResult(t=t, omega=omega, theta=theta, envelope=env, Emax=float(env[k]),
                       Omega_p=float(omega[k]), params=p, alpha=float(alpha),
                       omega_start=w0, omega_end=w1, h=float(h))
