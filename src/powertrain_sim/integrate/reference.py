"""Offline accuracy reference: the same model equations through scipy's solve_ivp.

The right-hand side is the model's own compiled ``rhs`` (one set of equations, not a
copy), driven by the same first-order-hold input as the stepper. LSODA with tight
tolerances; the input's kinks at the sample times are integration breakpoints.
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

from ..models import frame as F
from ..models import get_model
from ..params import DrivelineParams


def reference_solution(
    params: DrivelineParams,
    t: np.ndarray,
    omega0: np.ndarray,
    model: str = "4dof",
    rtol: float = 1e-9,
    method: str = "LSODA",
    block: int = 50,
) -> np.ndarray:
    """Frames at every sample time of (t, omega0), starting from drag equilibrium.

    The integration restarts every ``block`` samples on a breakpoint of the input (its
    derivative jumps there), which keeps the implicit solver's history clean.
    """
    mod = get_model(model)
    p = params.as_array()
    t = np.asarray(t, dtype=np.float64)
    w = np.asarray(omega0, dtype=np.float64)
    x = mod.equilibrium(params, w[0])
    scale = np.abs(mod.state_limits(params)) * 1e-3
    atol = rtol * scale
    dx = np.empty_like(x)

    def f(tt: float, xx: np.ndarray) -> np.ndarray:
        mod.rhs(xx, float(np.interp(tt, t, w)), p, dx)
        return dx.copy()

    frames = np.zeros((t.size, F.NCOL))
    frames[:, F.T] = t
    frames[:, F.OMEGA0] = w
    frames[1:, F.THETA0] = np.cumsum(0.5 * (w[1:] + w[:-1]) * np.diff(t))
    mod.write_frame(x, w[0], p, frames[0])
    for a in range(0, t.size - 1, block):
        b = min(a + block, t.size - 1)
        sol = solve_ivp(f, (t[a], t[b]), x, method=method, t_eval=t[a + 1: b + 1],
                        rtol=rtol, atol=atol, max_step=float(t[b] - t[a]))
        if not sol.success:
            raise RuntimeError(f"reference integration failed at t = {t[a]:.4f} s: {sol.message}")
        for j, k in enumerate(range(a + 1, b + 1)):
            mod.write_frame(np.ascontiguousarray(sol.y[:, j]), w[k], p, frames[k])
        x = np.ascontiguousarray(sol.y[:, -1])
    return frames
