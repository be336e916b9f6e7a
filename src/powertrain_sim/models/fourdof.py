"""4DOF torsional driveline with flywheel motion input, Eqs. (2)-(7).

Chain: flywheel (input) -[clutch damper T01, C01]- I1 hub -[K12, C12]- I2 input shaft and
headset gear -[mesh 2-3]- I3 countershaft -[mesh 3-4]- I4 unloaded output gear.

State x (8): theta01, theta12 (rad), delta23, delta34 (m), omega1..omega4 (rad/s).
Elastic coordinates are integrated directly instead of absolute angles: they stay small,
so the backlash band (0.1 mm) is resolved to machine precision however long the run, and
the flywheel angle is not needed inside the model (theta01' = omega0 - omega1).

Sign convention: the engine turns +. External meshes make the countershaft turn -
(omega3 ~ -(r_hi/r_ho) omega2) and the output gear + again. Drag torques resist rotation,
so T_D2 enters Eq. (4) with the opposite sign to Eqs. (3) and (5); the mean drag presses
the headset pair onto its +b/2 flank and the unloaded pair onto -b/2 (``equilibrium``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit
from scipy.linalg import eigh
from scipy.optimize import brentq

from ..elements import damper_torque, mesh_force
from ..params import INDEX, DrivelineParams
from . import frame as F

NSTATE = 8
_I1, _I2, _I3, _I4 = INDEX["I1"], INDEX["I2"], INDEX["I3"], INDEX["I4"]
_K12, _KG, _B = INDEX["K12"], INDEX["Kg"], INDEX["b"]
_RHI, _RHO, _RUI, _RUO = INDEX["r_hi"], INDEX["r_ho"], INDEX["r_ui"], INDEX["r_uo"]
_C01, _C12, _C23, _C34 = INDEX["C01"], INDEX["C12"], INDEX["C23"], INDEX["C34"]
_KI, _KIIC, _KIID, _KIII = INDEX["K_I"], INDEX["K_II_c"], INDEX["K_II_d"], INDEX["K_III"]
_PIC, _PID, _PIIC, _PIID = INDEX["phi_I_c"], INDEX["phi_I_d"], INDEX["phi_II_c"], INDEX["phi_II_d"]
_TP, _HI, _HIIC, _HIID = INDEX["Tp"], INDEX["H_I"], INDEX["H_II_c"], INDEX["H_II_d"]
_TD1, _TD2, _TD3 = INDEX["T_D1"], INDEX["T_D2"], INDEX["T_D3"]
_ETH, _EOM = INDEX["eps_theta01"], INDEX["eps_dtheta01"]


@njit(cache=True, inline="always", error_model="numpy")
def clutch_torque(theta01: float, dtheta01: float, p: np.ndarray) -> float:
    """T01 = Ts + TH, Eq. (1), from the packed parameters."""
    return damper_torque(theta01, dtheta01, p[_KI], p[_KIIC], p[_KIID], p[_KIII],
                         p[_PIC], p[_PID], p[_PIIC], p[_PIID], p[_TP],
                         p[_HI], p[_HIIC], p[_HIID], p[_ETH], p[_EOM])


@njit(cache=True, error_model="numpy")
def rhs(x: np.ndarray, omega0: float, p: np.ndarray, dx: np.ndarray) -> None:
    """dx/dt of the 4DOF model for flywheel speed omega0 (rad/s); writes into dx."""
    th01, th12, d23, d34, w1, w2, w3, w4 = x[0], x[1], x[2], x[3], x[4], x[5], x[6], x[7]
    r_hi, r_ho, r_ui, r_uo = p[_RHI], p[_RHO], p[_RUI], p[_RUO]
    dth01 = omega0 - w1
    dd23 = r_hi * w2 + r_ho * w3  # Eq. (6) argument, rate
    dd34 = r_ui * w3 + r_uo * w4  # Eq. (7) argument, rate
    t01 = clutch_torque(th01, dth01, p) + p[_C01] * dth01
    t12 = p[_K12] * th12 + p[_C12] * (w1 - w2)
    f23 = mesh_force(d23, p[_KG], p[_B]) + p[_C23] * dd23
    f34 = mesh_force(d34, p[_KG], p[_B]) + p[_C34] * dd34
    dx[0] = dth01
    dx[1] = w1 - w2
    dx[2] = dd23
    dx[3] = dd34
    dx[4] = (t01 - t12) / p[_I1]  # Eq. (2)
    dx[5] = (t12 - f23 * r_hi - p[_TD3]) / p[_I2]  # Eq. (3)
    dx[6] = (-f23 * r_ho - f34 * r_ui + p[_TD2]) / p[_I3]  # Eq. (4), drag resists omega3 < 0
    dx[7] = (-f34 * r_uo - p[_TD1]) / p[_I4]  # Eq. (5)


@njit(cache=True, error_model="numpy")
def write_frame(x: np.ndarray, omega0: float, p: np.ndarray, row: np.ndarray) -> None:
    """Fill columns theta01..F34 of a frame row from the state."""
    for i in range(NSTATE):
        row[F.THETA01 + i] = x[i]
    row[F.T01] = clutch_torque(x[0], omega0 - x[4], p)
    row[F.F23] = mesh_force(x[2], p[_KG], p[_B])
    row[F.F34] = mesh_force(x[3], p[_KG], p[_B])


def state_limits(p: DrivelineParams) -> np.ndarray:
    """Bounds beyond which the state is taken as diverged (not physical for any driveline)."""
    th_max = 10.0 * (max(p.phi_I_d + p.phi_II_d, p.phi_I_c + p.phi_II_c) + 0.1)
    d_max = 1e3 * max(p.b, 1e-4)
    w_max = 5e3  # rad/s, ~48 000 rpm
    return np.array([th_max, th_max, d_max, d_max, w_max, w_max, w_max, w_max])


def stable_step(p: DrivelineParams) -> float:
    """Largest RK4 substep (s) with a safety factor 2 inside the stability region.

    Classical RK4 is stable for |h omega| < 2.83 on the imaginary axis and |h lambda| < 2.78
    on the real one. The fastest oscillation is the highest linear mode with the stiffest
    clutch stage (the stopper K_III); the fastest decay is the smoothed dry friction,
    lambda = H_max / (2 eps_dtheta01 I1).
    """
    omega = 2.0 * np.pi * max(modes(p.replace(K_I=k), "I").frequencies_hz[-1]
                              for k in (p.K_I, p.K_II_c, p.K_II_d, p.K_III))
    h = 1.4 / omega
    if p.eps_dtheta01 > 0:
        lam = max(p.H_I, p.H_II_c, p.H_II_d) / (2.0 * p.eps_dtheta01 * p.I1)
        h = min(h, 1.39 / max(lam, 1e-30))
    return h


def equilibrium(p: DrivelineParams, omega0: float) -> np.ndarray:
    """Steady state at constant flywheel speed under the drag torques alone.

    Every pair rests on its nominal flank: F34 r_uo = -T_D1 (delta34 < -b/2),
    F23 r_ho = T_D2 + T_D1 r_ui/r_uo (delta23 > b/2), T12 = T01 = T_D3 + F23 r_hi.
    """
    f34 = -p.T_D1 / p.r_uo
    f23 = (p.T_D2 - f34 * p.r_ui) / p.r_ho
    t12 = p.T_D3 + f23 * p.r_hi
    d34 = f34 / p.Kg - 0.5 * p.b
    d23 = f23 / p.Kg + 0.5 * p.b
    w1 = omega0
    w3 = -p.ratio_head * omega0
    w4 = p.ratio_out * omega0
    return np.array([damper_angle(p, t12), t12 / p.K12, d23, d34, w1, w1, w3, w4])


def damper_angle(p: DrivelineParams, torque: float) -> float:
    """theta01 at which the static spring torque Ts equals ``torque`` (N m)."""
    arr = p.as_array()

    def gap(th: float) -> float:
        return clutch_torque(th, 0.0, arr) - torque

    span = 10.0 * (p.phi_I_d + p.phi_II_d + p.phi_I_c + p.phi_II_c) + 1.0
    if gap(0.0) == 0.0:
        return 0.0
    return float(brentq(gap, -span, span, xtol=1e-14, rtol=1e-12))


# --- linearisation, Table 1 ----------------------------------------------------------------

STAGES = ("I", "II_d", "II_c")


def clutch_stiffness(p: DrivelineParams, stage: str) -> float:
    """Linear clutch stiffness of one stage (N m/rad)."""
    try:
        return {"I": p.K_I, "II_d": p.K_II_d, "II_c": p.K_II_c}[stage]
    except KeyError:
        raise ValueError(f"unknown clutch stage '{stage}', expected one of {STAGES}") from None


def linear_matrices(p: DrivelineParams, stage: str = "I") -> tuple[np.ndarray, np.ndarray]:
    """Mass and stiffness matrices in theta1..theta4: b = 0, one stage, flywheel fixed."""
    kc, kg = clutch_stiffness(p, stage), p.Kg
    r_hi, r_ho, r_ui, r_uo = p.r_hi, p.r_ho, p.r_ui, p.r_uo
    m = np.diag([p.I1, p.I2, p.I3, p.I4])
    k = np.array([
        [kc + p.K12, -p.K12, 0.0, 0.0],
        [-p.K12, p.K12 + kg * r_hi**2, kg * r_hi * r_ho, 0.0],
        [0.0, kg * r_hi * r_ho, kg * (r_ho**2 + r_ui**2), kg * r_ui * r_uo],
        [0.0, 0.0, kg * r_ui * r_uo, kg * r_uo**2],
    ])
    return m, k


@dataclass(frozen=True)
class Modes:
    """Natural frequencies (Hz, ascending) and eigenvector magnitudes.

    ``shapes[i]`` has 5 entries, flywheel (fixed, 0), hub, input shaft, countershaft,
    output gear, in rotations, scaled so that the largest magnitude is 1.
    """

    stage: str
    frequencies_hz: tuple[float, ...]
    shapes: tuple[tuple[float, ...], ...]


def modes(p: DrivelineParams, stage: str = "I") -> Modes:
    """Eigen-solution of the linearised model (Table 1)."""
    m, k = linear_matrices(p, stage)
    lam, vec = eigh(k, m)
    freqs = np.sqrt(np.clip(lam, 0.0, None)) / (2.0 * np.pi)
    shapes = []
    for j in range(vec.shape[1]):
        v = np.abs(vec[:, j])
        shapes.append(tuple(float(a) for a in np.concatenate([[0.0], v / v.max()])))
    return Modes(stage, tuple(float(f) for f in freqs), tuple(shapes))
