"""The compiled real-time integrator: the exact flow per mode (or RK4), event-located switches.

Between two input samples (t_a, w_a) and (t_b, w_b) the flywheel speed is linear in time
(first-order hold; its slope a0 is the flywheel acceleration), which is also what the
reference integrator sees. The interval is cut into n substeps, n the smallest multiple of
``n_out`` with (t_b - t_a)/n <= h_max (to 0.1 %: ``STAMP_SLACK``), so every interval ends
exactly on its sample time and yields ``n_out`` frames, evenly spaced for evenly spaced
stamps. (Method "exp" keeps one substep length while the stamps' intervals stay within
5 % of it, the last substep of each interval taking up the rest: jittery stamps then need
no new matrix exponentials.) The flywheel angle is integrated by the trapezoidal rule,
exact for a linear speed.

Nonsmooth laws without smoothing (docs/model.md): each model's right-hand side is smooth
within a discrete ``mode`` (damper region, stick/slip, mesh contact states), and linear.
A substep is taken in the current mode (method "exp": the exact flow exp(M h), cached per
mode; "rk4": classical RK4); if a switching function of the model is negative at its end,
the crossing time is found on the cubic Hermite interpolant of that function (values and
rates at both ends; the earliest of those that fired; "exp" refines it by a Newton step
on the exact flow), the step is redone up to the crossing, the mode changes there and the
rest of the substep follows in the new mode. At most ``max_events`` switches per substep
are located (the bound that keeps the cost per sample bounded, see ``Stepper``); beyond it
the substep completes in the mode it is in, and the count of such substeps is returned.
Method "exp_unlocated" (the observer's members, docs/model.md) skips the location: a switch
is taken at the end of the substep in which its function turned negative.

Metrics at the integrator's resolution: every substep end adds to a record per output
row (``models.frame.SUB_COLUMNS``), so that the metrics do not depend on the output rate.
"""

from __future__ import annotations

import math

import numpy as np

from .._jit import njit
from ..models import fourdof, twodof
from ..models import frame as F
from ..models.records import record_add as _record
from ..models.records import record_clear as _reset_record

#: Model codes of the kernel. ``advance`` dispatches on them to a copy of the loop compiled
#: for each model's functions; numba caches that on disk, where functions passed in from
#: Python would be compiled again in every process.
MODEL_CODES: dict[str, int] = {"4dof": 0, "2dof": 1}
NSWITCH = fourdof.NSWITCH
_B = fourdof._B


@njit(cache=True, error_model="numpy")
def advance(model, method, x, mode, p, limits, t_a, w_a, theta0, ts, ws, h_max, n_out,
            max_events, out, mean, sub, counts, cache):
    """Advance state ``x`` and ``mode`` (in place) through samples ``ts, ws``; fill ``out``
    with frames and ``sub`` with the metric records. See ``_advance``."""
    if model == 0:
        return _advance(fourdof.rhs, fourdof.write_frame, fourdof.metric_state,
                        fourdof.switching, fourdof.switching_rates, fourdof.transition, method,
                        x, mode, p, limits, t_a, w_a, theta0, ts, ws, h_max, n_out, max_events,
                        out, mean, sub, counts, cache)
    return _advance(twodof.rhs, twodof.write_frame, twodof.metric_state,
                    twodof.switching, twodof.switching_rates, twodof.transition, method,
                    x, mode, p, limits, t_a, w_a, theta0, ts, ws, h_max, n_out, max_events,
                    out, mean, sub, counts, cache)


@njit(cache=True, inline="always", error_model="numpy")
def _rk4(rhs, x, w0, a0, h, mode, p, k1, k2, k3, k4, xt, xn):
    """One classical RK4 step of size h from x (kept) into xn; k1 = rhs(x)."""
    nx = x.shape[0]
    wm = w0 + 0.5 * a0 * h
    rhs(x, w0, a0, mode, p, k1)
    for j in range(nx):
        xt[j] = x[j] + 0.5 * h * k1[j]
    rhs(xt, wm, a0, mode, p, k2)
    for j in range(nx):
        xt[j] = x[j] + 0.5 * h * k2[j]
    rhs(xt, wm, a0, mode, p, k3)
    for j in range(nx):
        xt[j] = x[j] + h * k3[j]
    rhs(xt, w0 + a0 * h, a0, mode, p, k4)
    for j in range(nx):
        xn[j] = x[j] + h / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])



#: Integration methods of the kernel. "exp_unlocated": the exact flow, but a switch is taken
#: at the end of the substep in which it fired (not located: the state is put onto the
#: boundary there, as at a located one); first order in the substep, and an order of
#: magnitude cheaper an event (docs/model.md).
METHOD_CODES: dict[str, int] = {"exp": 0, "rk4": 1, "exp_unlocated": 2}
#: An interval up to 0.1 % longer than n substeps of h_max still gets n: stamps rounded to
#: the clock's resolution (ns, or a float's ulp at the epoch) then keep the substep grid.
STAMP_SLACK = 1e-3
NMODES = 5 * 3 * 3 * 3  # damper region x friction x mesh 2-3 x mesh 3-4
TAYLOR_TERMS = 30  # of exp(M h) with |lambda| h <= 2 (h is capped so): error < 2^30/30! ~ 4e-24


@njit(cache=True, inline="always", error_model="numpy")
def mode_index(mode) -> int:
    """Index of a mode in the per-mode caches."""
    return (((mode[0] + 2) * 3 + mode[1] + 1) * 3 + mode[2] + 1) * 3 + mode[3] + 1


@njit(cache=True, error_model="numpy")
def _build_matrix(rhs, mode, p, nx, m):
    """Within a mode the model is affine in (x, omega0, a0): dz/dt = M z for the augmented
    z = [x, omega0, a0, 1] (omega0' = a0, a0' = 0). M's columns come from the model's own
    rhs at unit vectors (exact: rhs is affine within a mode), so no equation is copied."""
    nz = nx + 3
    xa, c0, d = np.zeros(nx), np.empty(nx), np.empty(nx)
    rhs(xa, 0.0, 0.0, mode, p, c0)
    for i in range(nz):
        for j in range(nz):
            m[i, j] = 0.0
    for j in range(nx):
        xa[j] = 1.0
        rhs(xa, 0.0, 0.0, mode, p, d)
        xa[j] = 0.0
        for i in range(nx):
            m[i, j] = d[i] - c0[i]
    rhs(xa, 1.0, 0.0, mode, p, d)
    for i in range(nx):
        m[i, nx] = d[i] - c0[i]
    rhs(xa, 0.0, 1.0, mode, p, d)
    for i in range(nx):
        m[i, nx + 1] = d[i] - c0[i]
        m[i, nx + 2] = c0[i]
    m[nx, nx + 1] = 1.0


@njit(cache=True, error_model="numpy")
def _expm(m, h, e):
    """e = exp(M h) by its Taylor series (|lambda| h <= 2 by the step cap; no squaring)."""
    nz = m.shape[0]
    term = np.eye(nz)
    nxt = np.empty((nz, nz))
    for i in range(nz):
        for j in range(nz):
            e[i, j] = term[i, j]
    for k in range(1, TAYLOR_TERMS + 1):
        f = h / k
        for i in range(nz):
            for j in range(nz):
                acc = 0.0
                for q in range(nz):
                    acc += term[i, q] * m[q, j]
                nxt[i, j] = acc * f
        for i in range(nz):
            for j in range(nz):
                term[i, j] = nxt[i, j]
                e[i, j] += nxt[i, j]


@njit(cache=True, error_model="numpy")
def _flow(m, z, tau, out, term, nxt):
    """out = exp(M tau) z by the Taylor series on the vector (partial steps at events),
    summed until a term no longer changes any component (at most TAYLOR_TERMS).

    The augmented part is done by hand: of its terms only omega0's first one, tau a0, is
    not zero, so the series runs on the model's rows and columns alone after that."""
    nz = z.shape[0]
    nx = nz - 3
    for i in range(nz):
        out[i] = z[i]
    for i in range(nx):  # first term, with the input columns
        a = 0.0
        for q in range(nz):
            a += m[i, q] * z[q]
        term[i] = a * tau
        out[i] += term[i]
    out[nx] += tau * z[nx + 1]
    for k in range(2, TAYLOR_TERMS + 1):
        f = tau / k
        for i in range(nx):
            a = 0.0
            for q in range(nx):
                a += m[i, q] * term[q]
            nxt[i] = a * f
        # omega0's first term (tau a0) feeds the second term of the model rows
        if k == 2:
            for i in range(nx):
                nxt[i] += m[i, nx] * (tau * z[nx + 1]) * f
        small = True
        for i in range(nx):
            term[i] = nxt[i]
            before = out[i]
            out[i] += nxt[i]
            if out[i] != before:
                small = False
        if small:
            break


@njit(cache=True, error_model="numpy")
def _matrices(rhs, mode, p, nx, h, tol, cache_m, cache_e, valid, h_cached):
    """(M, exp(M h)) of the mode, built on first use and kept; the exponential is redone
    when h differs by more than ``tol`` (s: the rounding of the stamps) from the kept one's."""
    idx = mode_index(mode)
    if valid[idx] == 0:
        _build_matrix(rhs, mode, p, nx, cache_m[idx])
        valid[idx] = 1
    if valid[idx] == 1 or abs(h_cached[idx] - h) > tol:
        _expm(cache_m[idx], h, cache_e[idx])
        valid[idx] = 2
        h_cached[idx] = h
    return cache_m[idx], cache_e[idx]


@njit(cache=True, error_model="numpy")
def prefill(model, p, h, cache):
    """Build every mode's matrices for substep h ahead of time (at most 135 modes, ~30 us
    each), so that the first visit of a mode costs no exponential in the live path."""
    if model == 0:
        _prefill(fourdof.rhs, fourdof.NSTATE, 1, p, h, cache)
    else:
        _prefill(twodof.rhs, twodof.NSTATE, 0, p, h, cache)


@njit(cache=True, error_model="numpy")
def _prefill(rhs, nx, meshes, p, h, cache):
    cache_m, cache_e, valid, h_cached, grid = cache
    mode = np.zeros(4, dtype=np.int64)
    for k in range(-2, 3):
        for sl in range(-1, 2):
            for m23 in range(-meshes, meshes + 1):
                for m34 in range(-meshes, meshes + 1):
                    mode[0], mode[1], mode[2], mode[3] = k, sl, m23, m34
                    _matrices(rhs, mode, p, nx, h, 0.0, cache_m, cache_e, valid, h_cached)
    grid[0] = h


@njit(cache=True, inline="always", error_model="numpy")
def _hermite(s, g0, g1, m0, m1):
    s2 = s * s
    s3 = s2 * s
    return ((2.0 * s3 - 3.0 * s2 + 1.0) * g0 + (s3 - 2.0 * s2 + s) * m0
            + (-2.0 * s3 + 3.0 * s2) * g1 + (s3 - s2) * m1)


@njit(cache=True, inline="always", error_model="numpy")
def _first_negative(g) -> int:
    """Index of the first negative switching function, -1 if none."""
    for j in range(g.shape[0]):
        if g[j] < 0.0:
            return j
    return -1


@njit(cache=True, error_model="numpy")
def crossing(g0: float, g1: float, m0: float, m1: float) -> float:
    """Fraction s in [0, 1] of a step at which a switching function, >= 0 at the start
    (value g0, rate m0 per step) and < 0 at the end (g1, m1), goes negative: bisection of
    its cubic Hermite interpolant, returned on the negative side (so the event state has
    crossed). g0 < 0 (a jump at a sample time, e.g. of the flywheel acceleration): 0.
    The "exp" method refines the result by a Newton step on the exact flow; "rk4" keeps it
    (its own step error is larger)."""
    if g0 < 0.0:
        return 0.0
    lo, hi = 0.0, 1.0
    for _ in range(20):  # 1e-6 of the step: finer than the cubic's own error (~(w h)^4 / 384)
        mid = 0.5 * (lo + hi)
        if _hermite(mid, g0, g1, m0, m1) >= 0.0:
            lo = mid
        else:
            hi = mid
    return hi


@njit(cache=True, error_model="numpy")
def _advance(rhs, write_frame, metric_state, switching, switching_rates, transition, method,
             x, mode, p, limits, t_a, w_a, theta0, ts, ws, h_max, n_out, max_events,
             out, mean, sub, counts, cache):
    """Event-located integration through samples ``ts, ws`` with one model's functions.

    ``method`` 0 ("exp"): within a mode the model is linear with an input linear in time,
    so a substep is the exact flow z1 = exp(M h) z0 of the augmented state (one
    matrix-vector product with the mode's cached exponential); partial steps at events use
    the Taylor series of the flow on the vector, and the crossing time found on the cubic
    Hermite interpolant is refined by one Newton step on the exact flow. ``method`` 1
    ("rk4"): classical RK4 in the mode, crossing on the Hermite interpolant. ``method`` 2
    ("exp_unlocated"): method 0's flow, but a switching function negative at a substep's
    end changes the mode there (``transition`` at the end state), without location.

    ``out`` receives the instantaneous frame at each output instant. ``mean``, if it has
    as many rows as ``out`` (else it is ignored), receives the average of the frames at
    every substep end since the previous output instant: a boxcar low-pass at the substep
    rate before the decimation to the output rate, so that published signals do not alias.
    Columns t, theta0 and omega0 of ``mean`` stay instantaneous. ``sub`` (rows of ``out``,
    ``F.NSUB`` columns) receives the metric record of each output interval. ``counts``
    gets += [events located, substeps that reached ``max_events``]. ``cache``: the per-mode
    matrices of method 0 (kept by the caller between calls).

    Returns (k_bad, theta0): k_bad = -1 when every sample went through, else the index of
    the first sample after which the state was non-finite or out of ``limits``; frames
    from that sample on are not written and ``x`` is left as it was found there.
    """
    cache_m, cache_e, valid, h_cached, grid = cache
    nx = x.shape[0]
    nz = nx + 3
    k1, k2, k3, k4 = np.empty(nx), np.empty(nx), np.empty(nx), np.empty(nx)
    xt, xn, dxn = np.empty(nx), np.empty(nx), np.empty(nx)
    z0, z1, term, nxt = np.empty(nz), np.empty(nz), np.empty(nz), np.empty(nz)
    g0, g1 = np.empty(NSWITCH), np.empty(NSWITCH)
    gd0, gd1 = np.empty(NSWITCH), np.empty(NSWITCH)
    averaging = mean.shape[0] == out.shape[0]
    tmp = np.zeros(out.shape[1])
    acc = np.zeros(out.shape[1])
    rec = np.empty(F.NSUB)
    b = p[_B]
    row = 0
    for k in range(ts.shape[0]):
        dt = ts[k] - t_a
        n_per = max(1, math.ceil(dt / (h_max * n_out) * (1.0 - STAMP_SLACK)))
        n = n_per * n_out
        h = dt / n
        slope = (ws[k] - w_a) / dt
        tol = 8.0 * 2.220446049250313e-16 * (abs(ts[k]) + 1.0) / n
        if method != 1:
            # Substeps of the kept length grid[0] (whose exponentials are cached), the last
            # one taking up the rest of the interval: jittery stamps then cost one Taylor
            # flow a sample instead of new exponentials. A new length when h moves by > 5 %.
            last = dt - (n - 1) * grid[0]
            if not (abs(h - grid[0]) <= 0.05 * grid[0] and 0.0 < last <= 2.0 * grid[0]):
                grid[0] = h
            h = grid[0]
        _reset_record(rec)
        if method != 1:  # this mode's matrices, fetched again only where the mode changes
            m, e = _matrices(rhs, mode, p, nx, h, tol, cache_m, cache_e, valid, h_cached)
        for i in range(n):
            tau, tau_end = i * h, (i + 1) * h
            if i == n - 1:
                tau_end = dt
            w_end = w_a + slope * tau_end
            located = 0
            while True:
                hh = tau_end - tau
                w_start = w_a + slope * tau
                if method != 1:
                    for q in range(nx):
                        z0[q] = x[q]
                    z0[nx], z0[nx + 1], z0[nx + 2] = w_start, slope, 1.0
                    if located == 0 and abs(hh - h) <= tol:  # a whole substep: cached exp
                        for r in range(nx):
                            a = 0.0
                            for q in range(nz):
                                a += e[r, q] * z0[q]
                            xn[r] = a
                    else:
                        _flow(m, z0, hh, z1, term, nxt)
                        for q in range(nx):
                            xn[q] = z1[q]
                else:
                    _rk4(rhs, x, w_start, slope, hh, mode, p, k1, k2, k3, k4, xt, xn)
                first = -1  # the first switching function negative at the substep's end
                if located < max_events:
                    switching(xn, w_end, slope, mode, p, g1)
                    first = _first_negative(g1)
                elif located == max_events:
                    counts[1] += 1
                    located += 1
                if first < 0:
                    break
                if method == 2:  # not located: the mode changes at the substep's end,
                    while first >= 0:  # once for each function still negative in the new mode
                        transition(xn, w_end, slope, mode, p, first)
                        located += 1
                        counts[0] += 1
                        first = -1
                        if located < max_events:
                            switching(xn, w_end, slope, mode, p, g1)
                            first = _first_negative(g1)
                        elif located == max_events:
                            counts[1] += 1
                    m, e = _matrices(rhs, mode, p, nx, h, tol, cache_m, cache_e, valid, h_cached)
                    break
                switching(x, w_start, slope, mode, p, g0)
                if method == 0:
                    rhs(x, w_start, slope, mode, p, k1)
                switching_rates(x, k1, slope, mode, p, gd0)
                rhs(xn, w_end, slope, mode, p, dxn)
                switching_rates(xn, dxn, slope, mode, p, gd1)
                s_best, j_best = 2.0, 0
                for j in range(NSWITCH):
                    if g1[j] < 0.0:
                        sj = crossing(g0[j], g1[j], gd0[j] * hh, gd1[j] * hh)
                        if sj < s_best:
                            s_best, j_best = sj, j
                t_ev = s_best * hh
                if t_ev > 0.0:
                    if method == 0:
                        _flow(m, z0, t_ev, z1, term, nxt)
                        # one Newton step on the exact flow: g_j(t_ev) / g_j'(t_ev)
                        w_ev = w_start + slope * t_ev
                        switching(z1[:nx], w_ev, slope, mode, p, g1)
                        rhs(z1[:nx], w_ev, slope, mode, p, dxn)
                        switching_rates(z1[:nx], dxn, slope, mode, p, gd1)
                        if gd1[j_best] != 0.0:
                            t_new = t_ev - g1[j_best] / gd1[j_best]
                            if 0.0 < t_new <= hh:
                                _flow(m, z1, t_new - t_ev, z0, term, nxt)  # a short flow
                                t_ev = t_new
                                for q in range(nz):
                                    z1[q] = z0[q]
                        for q in range(nx):
                            x[q] = z1[q]
                    else:
                        _rk4(rhs, x, w_start, slope, t_ev, mode, p, k1, k2, k3, k4, xt, xn)
                        for q in range(nx):
                            x[q] = xn[q]
                    tau = min(tau + t_ev, tau_end)
                transition(x, w_a + slope * tau, slope, mode, p, j_best)
                if method == 0:
                    m, e = _matrices(rhs, mode, p, nx, h, tol, cache_m, cache_e, valid, h_cached)
                located += 1
                counts[0] += 1
            for j in range(nx):
                x[j] = xn[j]
            w0 = w_a + slope * (i * h)
            theta0 += 0.5 * (w0 + w_end) * (tau_end - i * h)
            t_end = ts[k] if i == n - 1 else t_a + (i + 1) * h
            w1, d23, d34 = metric_state(x, p)
            _record(rec, t_end, w_end - w1, d23, d34, b)
            at_output = (i + 1) % n_per == 0
            if averaging or at_output:
                write_frame(x, w_end, slope, mode, p, tmp)
            if averaging:
                for c in range(F.THETA01, tmp.shape[0]):
                    acc[c] += tmp[c]
            if at_output:
                out[row, F.T] = t_end
                out[row, F.THETA0] = theta0
                out[row, F.OMEGA0] = w_end
                for c in range(F.THETA01, tmp.shape[0]):
                    out[row, c] = tmp[c]
                for c in range(F.NSUB):
                    sub[row, c] = rec[c]
                _reset_record(rec)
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
        t_a = ts[k]
        w_a = ws[k]
    return -1, theta0
