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
from numba import njit

from ..params import INDEX, DrivelineParams
from . import fourdof
from . import frame as F
from .fourdof import clutch_torque, damper_angle

NSTATE = 2
_I1, _I2, _I3, _I4 = INDEX["I1"], INDEX["I2"], INDEX["I3"], INDEX["I4"]
_RHI, _RHO, _RUI, _RUO = INDEX["r_hi"], INDEX["r_ho"], INDEX["r_ui"], INDEX["r_uo"]
_B, _C01 = INDEX["b"], INDEX["C01"]
_TD1, _TD2, _TD3 = INDEX["T_D1"], INDEX["T_D2"], INDEX["T_D3"]


@njit(cache=True, inline="always", error_model="numpy")
def _ratios(p: np.ndarray) -> tuple[float, float]:
    gh = p[_RHI] / p[_RHO]
    return gh, gh * p[_RUI] / p[_RUO]


@njit(cache=True, error_model="numpy")
def rhs(x: np.ndarray, omega0: float, p: np.ndarray, dx: np.ndarray) -> None:
    """dx/dt of the 2DOF model; writes into dx."""
    gh, go = _ratios(p)
    inertia = p[_I1] + p[_I2] + p[_I3] * gh * gh + p[_I4] * go * go
    drag = p[_TD3] + p[_TD2] * gh + p[_TD1] * go
    dth01 = omega0 - x[1]
    t01 = clutch_torque(x[0], dth01, p) + p[_C01] * dth01
    dx[0] = dth01
    dx[1] = (t01 - drag) / inertia  # Eq. (10)


@njit(cache=True, error_model="numpy")
def write_frame(x: np.ndarray, omega0: float, p: np.ndarray, row: np.ndarray) -> None:
    """Frame of the rigid gearbox: speeds by kinematics, mesh forces from rigid dynamics."""
    gh, go = _ratios(p)
    dx = np.empty(2)
    rhs(x, omega0, p, dx)
    w1, a1 = x[1], dx[1]
    f34 = (-p[_TD1] - p[_I4] * go * a1) / p[_RUO]
    f23 = (p[_TD2] + p[_I3] * gh * a1 - f34 * p[_RUI]) / p[_RHO]
    half = 0.5 * p[_B]
    row[F.THETA01] = x[0]
    row[F.THETA12] = 0.0
    row[F.DELTA23] = half
    row[F.DELTA34] = -half
    row[F.OMEGA1] = w1
    row[F.OMEGA2] = w1
    row[F.OMEGA3] = -gh * w1
    row[F.OMEGA4] = go * w1
    row[F.T01] = clutch_torque(x[0], omega0 - w1, p)
    row[F.F23] = f23
    row[F.F34] = f34


def state_limits(p: DrivelineParams) -> np.ndarray:
    return fourdof.state_limits(p)[[0, 4]]


def stable_step(p: DrivelineParams) -> float:
    """Largest stable RK4 substep (s), safety factor 2 (see ``fourdof.stable_step``)."""
    omega = np.sqrt(max(p.K_I, p.K_II_c, p.K_II_d, p.K_III) / p.I_reduced)
    h = 1.4 / omega
    if p.eps_dtheta01 > 0:
        h_fric = max(p.H_I, p.H_II_c, p.H_II_d, 1e-30)
        h = min(h, 1.39 * 2.0 * p.eps_dtheta01 * p.I_reduced / h_fric)
    return h


def equilibrium(p: DrivelineParams, omega0: float) -> np.ndarray:
    """Steady state at constant flywheel speed: the damper carries the reflected drag."""
    return np.array([damper_angle(p, p.T_D_reduced), omega0])
