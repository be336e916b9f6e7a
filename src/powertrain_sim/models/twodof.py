"""Reduced semi-definite 2DOF model, Eq. (10): hub and gearbox lumped, no backlash.

I theta1'' + C01 (theta1' - theta0') - T01 = -T_D with the kinematically exact reflected
inertia I = I1 + I2 + I3 (r_hi/r_ho)^2 + I4 (r_hi r_ui / (r_ho r_uo))^2 and drag
T_D = T_D3 + T_D2 (r_hi/r_ho) + T_D1 (r_hi r_ui / (r_ho r_uo)) (equal power).

State x (2): theta01 (rad), omega1 (rad/s). Frames carry the rigid gearbox: theta12 = 0,
each pair held exactly on its nominal flank (delta23 = +b/2, delta34 = -b/2: no backlash,
so no rattle), speeds by kinematics, and the mesh forces that the rigid motion needs (a
negative F23 is a torque reversal, which the 4DOF model would show as an impact).
"""

from __future__ import annotations

import numpy as np

from .._jit import njit
from ..elements.modes import BIG, slip_after, stage_bounds, stage_of
from ..params import INDEX, DrivelineParams
from . import fourdof
from . import frame as F
from .fourdof import NMODE, SLIP, STAGE, damper_angle, height, spring

NSTATE = 2
NSWITCH = fourdof.NSWITCH  # same layout; the mesh entries never fire
_I1, _I2, _I3, _I4 = INDEX["I1"], INDEX["I2"], INDEX["I3"], INDEX["I4"]
_RHI, _RHO, _RUI, _RUO = INDEX["r_hi"], INDEX["r_ho"], INDEX["r_ui"], INDEX["r_uo"]
_B, _C01 = INDEX["b"], INDEX["C01"]
_TD1, _TD2, _TD3 = INDEX["T_D1"], INDEX["T_D2"], INDEX["T_D3"]
_PIC, _PID, _PIIC, _PIID = INDEX["phi_I_c"], INDEX["phi_I_d"], INDEX["phi_II_c"], INDEX["phi_II_d"]


@njit(cache=True, inline="always", error_model="numpy")
def _ratios(p: np.ndarray) -> tuple[float, float]:
    gh = p[_RHI] / p[_RHO]
    return gh, gh * p[_RUI] / p[_RUO]


@njit(cache=True, inline="always", error_model="numpy")
def _inertia_drag(p: np.ndarray) -> tuple[float, float]:
    gh, go = _ratios(p)
    return (p[_I1] + p[_I2] + p[_I3] * gh * gh + p[_I4] * go * go,
            p[_TD3] + p[_TD2] * gh + p[_TD1] * go)


@njit(cache=True, error_model="numpy")
def hold_torque(x: np.ndarray, a0: float, mode: np.ndarray, p: np.ndarray) -> float:
    """Friction torque that keeps the hub stuck to the flywheel: I a0 + T_D - Ts, Eq. (10)."""
    inertia, drag = _inertia_drag(p)
    return inertia * a0 + drag - spring(x[0], mode[STAGE], p)


@njit(cache=True, error_model="numpy")
def rhs(x: np.ndarray, omega0: float, a0: float, mode: np.ndarray, p: np.ndarray,
        dx: np.ndarray) -> None:
    """dx/dt of the 2DOF model in ``mode``; writes into dx."""
    s = mode[SLIP]
    if s == 0:
        dx[0] = 0.0
        dx[1] = a0
        return
    inertia, drag = _inertia_drag(p)
    k = mode[STAGE]
    dth01 = omega0 - x[1]
    t01 = spring(x[0], k, p) + 0.5 * height(k, p) * s + p[_C01] * dth01  # Eq. (1)
    dx[0] = dth01
    dx[1] = (t01 - drag) / inertia  # Eq. (10)


@njit(cache=True, error_model="numpy")
def switching(x: np.ndarray, omega0: float, a0: float, mode: np.ndarray, p: np.ndarray,
              g: np.ndarray) -> None:
    """As ``fourdof.switching``: [0, 1] damper region bounds, [2, 3] friction."""
    lo, hi = stage_bounds(mode[STAGE], p[_PIC], p[_PID], p[_PIIC], p[_PIID])
    g[0] = x[0] - lo
    g[1] = hi - x[0]
    s = mode[SLIP]
    if s == 0:
        tr = hold_torque(x, a0, mode, p)
        half = 0.5 * height(mode[STAGE], p)
        g[2] = half - tr
        g[3] = half + tr
    else:
        g[2] = s * (omega0 - x[1])
        g[3] = BIG
    for j in range(4, NSWITCH):
        g[j] = BIG


@njit(cache=True, error_model="numpy")
def switching_rates(x: np.ndarray, dx: np.ndarray, a0: float, mode: np.ndarray,
                    p: np.ndarray, gd: np.ndarray) -> None:
    """Time derivatives of ``switching`` given dx = rhs(x)."""
    gd[0] = dx[0]
    gd[1] = -dx[0]
    s = mode[SLIP]
    gd[2] = 0.0 if s == 0 else s * (a0 - dx[1])  # stuck: theta01 and a0 constant
    gd[3] = 0.0
    for j in range(4, NSWITCH):
        gd[j] = 0.0


@njit(cache=True, error_model="numpy")
def transition(x: np.ndarray, omega0: float, a0: float, mode: np.ndarray, p: np.ndarray,
               j: int) -> None:
    """Change ``mode`` for the switching function j that reached zero (as fourdof's)."""
    if j <= 1:
        lo, hi = stage_bounds(mode[STAGE], p[_PIC], p[_PID], p[_PIIC], p[_PIID])
        x[0] = lo if j == 0 else hi
        mode[STAGE] += -1 if j == 0 else 1
    elif mode[SLIP] != 0:
        x[1] = omega0
        mode[SLIP] = slip_after(hold_torque(x, a0, mode, p), height(mode[STAGE], p))
    else:
        mode[SLIP] = 1 if j == 2 else -1


@njit(cache=True, error_model="numpy")
def write_frame(x: np.ndarray, omega0: float, a0: float, mode: np.ndarray, p: np.ndarray,
                row: np.ndarray) -> None:
    """Frame of the rigid gearbox: speeds by kinematics, mesh forces from rigid dynamics."""
    gh, go = _ratios(p)
    dx = np.empty(2)
    rhs(x, omega0, a0, mode, p, dx)
    w1, a1 = x[1], dx[1]
    f34 = (-p[_TD1] - p[_I4] * go * a1) / p[_RUO]
    f23 = (p[_TD2] + p[_I3] * gh * a1 - f34 * p[_RUI]) / p[_RHO]
    half = 0.5 * p[_B]
    k, s = mode[STAGE], mode[SLIP]
    th = 0.5 * height(k, p) * s if s != 0 else hold_torque(x, a0, mode, p)
    row[F.THETA01] = x[0]
    row[F.THETA12] = 0.0
    row[F.DELTA23] = half
    row[F.DELTA34] = -half
    row[F.OMEGA1] = w1
    row[F.OMEGA2] = w1
    row[F.OMEGA3] = -gh * w1
    row[F.OMEGA4] = go * w1
    row[F.T01] = spring(x[0], k, p) + th
    row[F.F23] = f23
    row[F.F34] = f34


@njit(cache=True, inline="always", error_model="numpy")
def metric_state(x: np.ndarray, p: np.ndarray) -> tuple[float, float, float]:
    """(omega1, delta23, delta34) of the rigid gearbox (each pair on its nominal flank)."""
    return x[1], 0.5 * p[_B], -0.5 * p[_B]


@njit(cache=True, error_model="numpy")
def mode_of(x: np.ndarray, omega0: float, a0: float, p: np.ndarray) -> np.ndarray:
    """The mode a state is in (see ``fourdof.mode_of``)."""
    mode = np.zeros(NMODE, dtype=np.int64)
    mode[STAGE] = stage_of(x[0], p[_PIC], p[_PID], p[_PIIC], p[_PIID])
    dth = omega0 - x[1]
    if dth != 0.0:
        mode[SLIP] = 1 if dth > 0.0 else -1
    else:
        mode[SLIP] = slip_after(hold_torque(x, a0, mode, p), height(mode[STAGE], p))
    return mode


def state_limits(p: DrivelineParams) -> np.ndarray:
    return fourdof.state_limits(p)[[0, 4]]


def stable_step(p: DrivelineParams) -> float:
    """Largest stable RK4 substep (s), safety factor 2 (see ``fourdof.stable_step``)."""
    omega = np.sqrt(max(p.K_I, p.K_II_c, p.K_II_d, p.K_III) / p.I_reduced)
    return 1.4 / omega


def equilibrium(p: DrivelineParams, omega0: float) -> np.ndarray:
    """Steady state at constant flywheel speed: the damper carries the reflected drag."""
    return np.array([damper_angle(p, p.T_D_reduced), omega0])
