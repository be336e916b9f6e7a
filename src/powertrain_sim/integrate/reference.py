"""Offline accuracy reference: the nonsmooth model integrated exactly by scipy's solve_ivp.

Within a mode (damper region, stick or slip, mesh contact states: elements/modes.py) the
model is smooth; scipy integrates it there with tight tolerances, its own event location
(on the method's dense output) finds where a switching function of the model crosses
zero, the mode changes at that instant (``transition``: a region or contact change, the
friction's stick/slip decision with the holding torque against H/2), and the integration
restarts from the event state. The input is the same first-order hold as the stepper's:
every sample interval is integrated separately, with its exact linear flywheel speed and
constant acceleration, so the kinks of the input are breakpoints and a stick can release
at a sample time where the acceleration jumps.

It shares only the equations (one set: the model's compiled ``rhs``, ``switching`` and
``transition``) with the stepper, not the integration or the event handling, and is itself
checked against closed-form solutions of each nonsmooth element (tests/test_reference.py).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.integrate import solve_ivp

from ..models import frame as F
from ..models import get_model
from ..models.records import record_add, record_clear
from ..params import DrivelineParams

MAX_EVENTS_PER_INTERVAL = 2000


@dataclass(frozen=True)
class Reference:
    """Frames at the sample times, metric records over ``n_sub`` points per interval (the
    stepper's substep grid by default), and the number of mode switches."""

    frames: np.ndarray
    sub: np.ndarray
    events: int


class _Switch:
    """The model's switching functions as scipy event callables (one evaluation per point)."""

    def __init__(self, mod, p: np.ndarray, mode: np.ndarray) -> None:
        self.mod, self.p, self.mode = mod, p, mode
        self.g = np.empty(mod.NSWITCH)
        self.key: tuple[float, float] | None = None
        self.w_a = self.t_a = self.a0 = 0.0

    def values(self, tt: float, y: np.ndarray) -> np.ndarray:
        key = (tt, float(y[0]) + 3.0 * float(y[-1]))
        if key != self.key:
            w = self.w_a + self.a0 * (tt - self.t_a)
            self.mod.switching(np.ascontiguousarray(y), w, self.a0, self.mode, self.p, self.g)
            self.key = key
        return self.g

    def event(self, j: int) -> _Event:
        return _Event(self, j)


class _Event:
    """Switching function j as a solve_ivp event: terminal, on the way down."""

    terminal = True
    direction = -1

    def __init__(self, switches: Any, j: int) -> None:
        self.switches, self.j = switches, j

    def __call__(self, tt: float, y: np.ndarray) -> float:
        # exactly 0 only on the boundary a transition has just put the state on: there it
        # counts as inside (scipy's first step can be so short that nothing moves)
        v = float(self.switches.values(tt, y)[self.j])
        return v if v != 0.0 else 1e-300


def exact_reference(
    params: DrivelineParams,
    t: np.ndarray,
    omega0: np.ndarray,
    model: str = "4dof",
    rtol: float = 1e-10,
    method: str = "DOP853",
    n_sub: int = 25,
    x0: np.ndarray | None = None,
) -> Reference:
    """Frames at every sample time of (t, omega0), starting from drag equilibrium (or x0)."""
    mod = get_model(model)
    p = params.as_array()
    t = np.asarray(t, dtype=np.float64)
    w = np.asarray(omega0, dtype=np.float64)
    x = mod.equilibrium(params, w[0]) if x0 is None else np.array(x0, dtype=np.float64)
    mode = mod.mode_of(x, w[0], 0.0, p)
    atol = rtol * np.abs(mod.state_limits(params)) * 1e-3
    sw = _Switch(mod, p, mode)
    events = [sw.event(j) for j in range(mod.NSWITCH)]
    dx = np.empty_like(x)

    def f(tt: float, xx: np.ndarray) -> np.ndarray:
        mod.rhs(np.ascontiguousarray(xx), sw.w_a + sw.a0 * (tt - sw.t_a), sw.a0, mode, p, dx)
        return dx.copy()

    frames = np.zeros((t.size, F.NCOL))
    frames[:, F.T] = t
    frames[:, F.OMEGA0] = w
    frames[1:, F.THETA0] = np.cumsum(0.5 * (w[1:] + w[:-1]) * np.diff(t))
    sub = np.zeros((t.size, F.NSUB))
    row = np.zeros(F.NCOL)
    b = params.b
    mod.write_frame(x, w[0], 0.0, mode, p, frames[0])
    record_clear(sub[0])
    record_add(sub[0], t[0], w[0] - frames[0, F.OMEGA1], frames[0, F.DELTA23],
               frames[0, F.DELTA34], b)
    n_events = 0
    g = np.empty(mod.NSWITCH)
    for k in range(t.size - 1):
        ta, tb = t[k], t[k + 1]
        sw.t_a, sw.w_a, sw.a0 = ta, w[k], (w[k + 1] - w[k]) / (tb - ta)
        grid = ta + (tb - ta) * np.arange(1, n_sub + 1) / n_sub
        grid[-1] = tb
        done = 0  # grid points written
        record_clear(sub[k + 1])
        t_cur = ta
        for _ in range(MAX_EVENTS_PER_INTERVAL):
            n_events += _immediate(mod, x, t_cur, sw, mode, p, g)
            if t_cur >= tb:
                break
            sol = solve_ivp(f, (t_cur, tb), x, method=method, t_eval=grid[done:], rtol=rtol,
                            atol=atol, events=events, max_step=tb - ta)
            if sol.status < 0:
                raise RuntimeError(f"reference integration failed at t = {t_cur:.6f} s: "
                                   f"{sol.message}")
            for j in range(len(sol.t)):
                tt, y = sol.t[j], np.ascontiguousarray(sol.y[:, j])
                wt = sw.w_a + sw.a0 * (tt - ta)
                mod.write_frame(y, wt, sw.a0, mode, p, row)
                record_add(sub[k + 1], grid[done], wt - row[F.OMEGA1], row[F.DELTA23],
                           row[F.DELTA34], b)
                done += 1
            if sol.status == 0:
                x = np.ascontiguousarray(sol.y[:, -1]) if len(sol.t) else x
                break
            fired = [(te[0], j) for j, te in enumerate(sol.t_events) if te.size]
            t_e, j = min(fired)
            x = np.ascontiguousarray(sol.y_events[j][0])
            mod.transition(x, sw.w_a + sw.a0 * (t_e - ta), sw.a0, mode, p, j)
            n_events += 1
            t_cur = t_e
        else:
            raise RuntimeError(f"more than {MAX_EVENTS_PER_INTERVAL} mode switches in the "
                               f"interval at t = {ta:.6f} s (Zeno behaviour?)")
        fr = frames[k + 1]
        mod.write_frame(x, w[k + 1], sw.a0, mode, p, fr)
    return Reference(frames, sub, n_events)


def _immediate(mod, x: np.ndarray, tt: float, sw: _Switch, mode: np.ndarray, p: np.ndarray,
               g: np.ndarray) -> int:
    """Transitions due at the start of a piece (a stick released by an acceleration step)."""
    n = 0
    w = sw.w_a + sw.a0 * (tt - sw.t_a)
    for _ in range(8):
        mod.switching(x, w, sw.a0, mode, p, g)
        j = int(np.argmin(g))
        if g[j] >= 0.0:
            break
        mod.transition(x, w, sw.a0, mode, p, j)
        n += 1
    sw.key = None
    return n


def reference_solution(
    params: DrivelineParams,
    t: np.ndarray,
    omega0: np.ndarray,
    model: str = "4dof",
    rtol: float = 1e-10,
    method: str = "DOP853",
) -> np.ndarray:
    """Frames of ``exact_reference`` at the sample times."""
    return exact_reference(params, t, omega0, model, rtol, method).frames
