"""The compiled fixed-step integrator: classical RK4 with a first-order-hold input.

Between two input samples (t_a, w_a) and (t_b, w_b) the flywheel speed is linear in time,
which is also what the reference integrator sees. The interval is cut into n equal
substeps, n the smallest multiple of ``n_out`` with (t_b - t_a)/n <= h_max, so every
interval ends exactly on its sample time and yields ``n_out`` evenly spaced frames.
The flywheel angle is integrated by the trapezoidal rule, exact for a linear speed.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..models import fourdof, twodof
from ..models import frame as F

#: Model codes of the kernel. ``advance`` dispatches on them to a copy of the loop compiled
#: for each model's functions; numba caches that on disk, where functions passed in from
#: Python would be compiled again in every process.
MODEL_CODES: dict[str, int] = {"4dof": 0, "2dof": 1}


@njit(cache=True, error_model="numpy")
def advance(model, x, p, limits, t_a, w_a, theta0, ts, ws, h_max, n_out, out, mean):
    """Advance state ``x`` (in place) through samples ``ts, ws``; fill ``out`` with frames.

    ``model`` is a code of ``MODEL_CODES``. See ``_advance`` for the result.
    """
    if model == 0:
        return _advance(fourdof.rhs, fourdof.write_frame,
                        x, p, limits, t_a, w_a, theta0, ts, ws, h_max, n_out, out, mean)
    return _advance(twodof.rhs, twodof.write_frame,
                    x, p, limits, t_a, w_a, theta0, ts, ws, h_max, n_out, out, mean)


@njit(cache=True, error_model="numpy")
def _advance(rhs, write_frame, x, p, limits, t_a, w_a, theta0, ts, ws, h_max, n_out, out, mean):
    """RK4 through samples ``ts, ws`` with the model functions ``rhs`` and ``write_frame``.

    ``out`` receives the instantaneous frame at each output instant. ``mean``, if it has
    as many rows as ``out`` (else it is ignored), receives the average of the frames at
    every substep end since the previous output instant: a boxcar low-pass at the substep
    rate before the decimation to the output rate, so that published signals do not alias.
    Columns t, theta0 and omega0 of ``mean`` stay instantaneous.

    Returns (k_bad, theta0): k_bad = -1 when every sample went through, else the index of
    the first sample after which the state was non-finite or out of ``limits``; frames
    from that sample on are not written and ``x`` is left as it was found there.
    """
    nx = x.shape[0]
    k1, k2, k3, k4, xt = np.empty(nx), np.empty(nx), np.empty(nx), np.empty(nx), np.empty(nx)
    averaging = mean.shape[0] == out.shape[0]
    tmp = np.zeros(out.shape[1])
    acc = np.zeros(out.shape[1])
    row = 0
    for k in range(ts.shape[0]):
        dt = ts[k] - t_a
        n_per = max(1, math.ceil(dt / (h_max * n_out) - 1e-9))
        n = n_per * n_out
        h = dt / n
        slope = (ws[k] - w_a) / dt
        for i in range(n):
            w0 = w_a + slope * (i * h)
            wm = w0 + 0.5 * slope * h
            w1 = w0 + slope * h
            rhs(x, w0, p, k1)
            for j in range(nx):
                xt[j] = x[j] + 0.5 * h * k1[j]
            rhs(xt, wm, p, k2)
            for j in range(nx):
                xt[j] = x[j] + 0.5 * h * k2[j]
            rhs(xt, wm, p, k3)
            for j in range(nx):
                xt[j] = x[j] + h * k3[j]
            rhs(xt, w1, p, k4)
            for j in range(nx):
                x[j] += h / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])
            theta0 += 0.5 * (w0 + w1) * h
            if averaging:
                write_frame(x, w1, p, tmp)
                for c in range(F.THETA01, tmp.shape[0]):
                    acc[c] += tmp[c]
            if (i + 1) % n_per == 0:
                out[row, F.T] = t_a + (i + 1) * h
                out[row, F.THETA0] = theta0
                out[row, F.OMEGA0] = w1
                write_frame(x, w1, p, out[row])
                if averaging:
                    for c in range(F.THETA01, tmp.shape[0]):
                        mean[row, c] = acc[c] / n_per
                        acc[c] = 0.0
                    for c in range(F.THETA01):
                        mean[row, c] = out[row, c]
                row += 1
        for j in range(nx):
            if not (abs(x[j]) <= limits[j]):  # also catches NaN
                return k, theta0
        out[row - 1, F.T] = ts[k]  # exact stamp, free of rounding in (i + 1) h
        if averaging:
            mean[row - 1, F.T] = ts[k]
        t_a = ts[k]
        w_a = ws[k]
    return -1, theta0
