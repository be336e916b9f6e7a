"""The compiled ensemble loop of the observer: predict every member, then update.

Member state z (``NZ`` = 9): the model's 8 states (models/fourdof.py) and a disturbance
torque d (N m) acting on the secondary side (hub and gearbox as one body). Per input
sample k (interval dt from the previous one):

    predict  x_i <- kernel(x_i, mode_i; omega0 linear over dt)        each member (exact flow)
             d_i <- d_i + q_d sqrt(dt) xi_0                           random walk of d
             x_i <- x_i + g (d_i dt + q_tau sqrt(dt) xi_1) / I_red    torque impulse, rigid mode
             theta01_i <- theta01_i + q_th sqrt(dt) xi_2
             A <- lambda A                                            inflation of the anomalies
    update   (measured hub speed y, variance R; H picks omega1)
             s = H P H' + R,   P H' = A' (A H') / (N - 1)
             K = P H' / s
             zbar <- zbar + K (y - H zbar)                            mean
             A <- A - alpha (A H') K',  alpha = 1 / (1 + sqrt(R / s)) square root (EnSRF)
    modes    mode_i <- mode_of(x_i)                                   the laws at the new state

g = (0, 0, 0, 0, 1, 1, -r_hi/r_ho, r_hi r_ui/(r_ho r_uo)) is the rigid motion of the
secondary side (the direction of the 12 Hz clutch mode below the shaft and mesh modes), so
the noise and the update do not ring the stiff shaft and meshes. The update is the serial
square-root filter of Whitaker & Hamill (2002): deterministic, no perturbed observations.
"""

from __future__ import annotations

import math

import numpy as np

from .._jit import njit
from ..integrate.kernel import advance
from ..models import fourdof
from ..models import frame as F
from ..models.records import frame_records
from ..signals.metrics import _accumulate
from ..signals.window import _slide

NX = fourdof.NSTATE
NZ = NX + 1  # the 8 states and the disturbance torque
D = NX  # index of the disturbance torque in z
OMEGA1 = 4  # index of omega1 in x
NOISE = 3  # standard normals per member and sample: drift, torque, theta01


@njit(cache=True, error_model="numpy")
def run_block(method, z, modes, p, limits, ts, ws, ys, t_a, w_a, theta0, h_max, max_events,
              cache, counts, noise, g, i_red, q, r_var, inflation, frames, std, resets):
    """Filter through samples ``ts, ws`` (flywheel) with hub measurements ``ys`` (NaN: none);
    ``method`` is the kernel's for the members (``METHOD_CODES``: "exp" or "exp_unlocated").

    ``z`` (members x NZ) and ``modes`` (members x 4) are updated in place; ``q`` =
    (q_d, q_tau, q_th); ``noise`` (samples x members x NOISE) standard normals. ``frames``
    and ``std`` (samples x F.NCOL) receive the posterior mean frame and the members'
    standard deviation per column; ``resets`` (samples) the members that left the state
    bounds there (``_restart_bad``). Returns theta0 at the end.
    """
    n_mem = z.shape[0]
    one_t, one_w = np.empty(1), np.empty(1)
    out, mean0, sub = np.empty((1, F.NCOL)), np.empty((0, F.NCOL)), np.empty((1, F.NSUB))
    rows = np.empty((n_mem, F.NCOL))
    bad = np.zeros(n_mem, dtype=np.int64)
    zbar, pht, ha = np.empty(NZ), np.empty(NZ), np.empty(n_mem)
    for k in range(ts.shape[0]):
        dt = ts[k] - t_a
        slope = (ws[k] - w_a) / dt
        one_t[0], one_w[0] = ts[k], ws[k]
        n_bad = 0
        # x_i <- kernel(x_i, mode_i; omega0 linear over dt), every member
        for i in range(n_mem):
            k_bad, _ = advance(0, method, z[i, :NX], modes[i], p, limits, t_a, w_a, 0.0, one_t,
                               one_w, h_max, 1, max_events, out, mean0, sub, counts, cache)
            bad[i] = 1 if k_bad >= 0 else 0
            n_bad += bad[i]
        resets[k] = n_bad
        if n_bad > 0:
            _restart_bad(z, bad, n_bad, g, ws[k])
        sq = math.sqrt(dt)
        for i in range(n_mem):
            # d_i <- d_i + q_d sqrt(dt) xi_0
            z[i, D] += q[0] * sq * noise[k, i, 0]
            # x_i <- x_i + g (d_i dt + q_tau sqrt(dt) xi_1) / I_red
            dw = (z[i, D] * dt + q[1] * sq * noise[k, i, 1]) / i_red
            for j in range(OMEGA1, NX):
                z[i, j] += g[j] * dw
            # theta01_i <- theta01_i + q_th sqrt(dt) xi_2
            z[i, 0] += q[2] * sq * noise[k, i, 2]
        _mean(z, zbar)
        if inflation != 1.0:  # A <- lambda A
            for i in range(n_mem):
                for j in range(NZ):
                    z[i, j] = zbar[j] + inflation * (z[i, j] - zbar[j])
        if not math.isnan(ys[k]):
            _update(z, zbar, ys[k], r_var, pht, ha)
        for i in range(n_mem):  # mode_i <- mode_of(x_i): the laws at the new state
            m = fourdof.mode_of(z[i, :NX], ws[k], slope, p)
            for j in range(4):
                modes[i, j] = m[j]
            fourdof.write_frame(z[i, :NX], ws[k], slope, modes[i], p, rows[i])
        theta0 += 0.5 * (w_a + ws[k]) * dt
        _moments(rows, frames[k], std[k])
        frames[k, F.T], frames[k, F.THETA0], frames[k, F.OMEGA0] = ts[k], theta0, ws[k]
        std[k, F.T], std[k, F.THETA0], std[k, F.OMEGA0] = 0.0, 0.0, 0.0
        t_a, w_a = ts[k], ws[k]
    return theta0


@njit(cache=True, error_model="numpy")
def _mean(z, zbar):
    n_mem = z.shape[0]
    for j in range(z.shape[1]):
        s = 0.0
        for i in range(n_mem):
            s += z[i, j]
        zbar[j] = s / n_mem


@njit(cache=True, error_model="numpy")
def _update(z, zbar, y, r_var, pht, ha):
    """Serial EnSRF update of z (members x NZ, mean zbar) with y = omega1 + v, var(v) = r_var."""
    n_mem = z.shape[0]
    # A H' (the members' omega1 anomalies); H P H' = |A H'|^2 / (N - 1)
    hp = 0.0
    for i in range(n_mem):
        ha[i] = z[i, OMEGA1] - zbar[OMEGA1]
        hp += ha[i] * ha[i]
    hp /= n_mem - 1
    # s = H P H' + R
    s = hp + r_var
    # K = P H' / s,  P H' = A' (A H') / (N - 1)
    for j in range(NZ):
        a = 0.0
        for i in range(n_mem):
            a += (z[i, j] - zbar[j]) * ha[i]
        pht[j] = a / (n_mem - 1) / s
    # y - H zbar
    innov = y - zbar[OMEGA1]
    # alpha = 1 / (1 + sqrt(R / s))
    alpha = 1.0 / (1.0 + math.sqrt(r_var / s))
    # zbar <- zbar + K (y - H zbar)
    for j in range(NZ):
        zbar[j] += pht[j] * innov
    # z_i <- zbar + a_i - alpha K (H a_i): the mean's shift plus the shrunk anomaly
    for i in range(n_mem):
        for j in range(NZ):
            z[i, j] += pht[j] * innov - alpha * pht[j] * ha[i]


@njit(cache=True, error_model="numpy")
def _restart_bad(z, bad, n_bad, g, omega0):
    """Members that diverged restart at the mean of the others; if all did, unloaded at
    rest relative to the flywheel (speeds g omega0, elastic coordinates 0, no disturbance)."""
    n_mem = z.shape[0]
    good = n_mem - n_bad
    for j in range(z.shape[1]):
        s = 0.0
        for i in range(n_mem):
            if bad[i] == 0:
                s += z[i, j]
        v = s / good if good > 0 else (g[j] * omega0 if j < NX else 0.0)
        for i in range(n_mem):
            if bad[i] == 1:
                z[i, j] = v


@njit(cache=True, error_model="numpy")
def _moments(rows, mean, std):
    n_mem = rows.shape[0]
    for c in range(rows.shape[1]):
        s = 0.0
        for i in range(n_mem):
            s += rows[i, c]
        mu = s / n_mem
        v = 0.0
        for i in range(n_mem):
            v += (rows[i, c] - mu) ** 2
        mean[c] = mu
        std[c] = math.sqrt(v / (n_mem - 1)) if n_mem > 1 else 0.0


@njit(cache=True, error_model="numpy")
def observe_one(method, z, modes, p, limits, ts, ws, ys, t_a, w_a, theta0, h_max, max_events,
                cache, counts, noise, g, i_red, q, r_var, inflation, frames, std, resets, sub,
                b, acc, run, width, b_win, ring, times, dmax, dmin, state, win):
    """One sample in one compiled call (the reason: ``powertrain_sim.one_sample``):
    ``run_block`` (``Observer.run_args``), the frames' records into ``sub`` (as
    ``frame_record``), ``_accumulate`` and ``_slide`` of them. Returns run_block's theta0
    and the first row the window did not take."""
    theta0 = run_block(method, z, modes, p, limits, ts, ws, ys, t_a, w_a, theta0, h_max,
                       max_events, cache, counts, noise, g, i_red, q, r_var, inflation, frames,
                       std, resets)
    frame_records(frames, b, sub)
    _accumulate(sub, b, acc, run)
    return theta0, _slide(ts, sub, width, b_win, ring, times, dmax, dmin, state, win, 0)
