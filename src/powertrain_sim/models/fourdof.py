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

Nonsmooth laws exactly (issue 12, docs/model.md): with the mode (damper region, stick or
slip, contact of each mesh; elements/modes.py) every law is linear in the state; the
switching functions say when the mode changes, ``transition`` changes it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._jit import njit
from ..elements.modes import (
    BIG,
    contact_bounds,
    contact_force,
    contact_of,
    slip_after,
    stage_bounds,
    stage_height,
    stage_of,
    stage_spring,
)
from ..params import INDEX, DrivelineParams
from . import frame as F

NSTATE = 8
NSWITCH = 8  # switching functions (see ``switching``)
_I1, _I2, _I3, _I4 = INDEX["I1"], INDEX["I2"], INDEX["I3"], INDEX["I4"]
_K12, _KG, _B = INDEX["K12"], INDEX["Kg"], INDEX["b"]
_RHI, _RHO, _RUI, _RUO = INDEX["r_hi"], INDEX["r_ho"], INDEX["r_ui"], INDEX["r_uo"]
_C01, _C12, _C23, _C34 = INDEX["C01"], INDEX["C12"], INDEX["C23"], INDEX["C34"]
_KI, _KIIC, _KIID, _KIII = INDEX["K_I"], INDEX["K_II_c"], INDEX["K_II_d"], INDEX["K_III"]
_PIC, _PID, _PIIC, _PIID = INDEX["phi_I_c"], INDEX["phi_I_d"], INDEX["phi_II_c"], INDEX["phi_II_d"]
_TP, _HI, _HIIC, _HIID = INDEX["Tp"], INDEX["H_I"], INDEX["H_II_c"], INDEX["H_II_d"]
_TD1, _TD2, _TD3 = INDEX["T_D1"], INDEX["T_D2"], INDEX["T_D3"]
_MD = INDEX["mesh_damping"]

# Mode vector (int64, see elements/modes.py): damper region, friction, the two meshes.
STAGE, SLIP, MESH23, MESH34 = 0, 1, 2, 3
NMODE = 4


@njit(cache=True, inline="always", error_model="numpy")
def spring(theta01: float, k: int, p: np.ndarray) -> float:
    """Ts of damper region k, Eqs. (1a)-(1g)."""
    return stage_spring(theta01, k, p[_KI], p[_KIIC], p[_KIID], p[_KIII],
                        p[_PIC], p[_PID], p[_PIIC], p[_PIID], p[_TP])


@njit(cache=True, inline="always", error_model="numpy")
def height(k: int, p: np.ndarray) -> float:
    """Hysteresis loop height H of region k, Eq. (1h)."""
    return stage_height(k, p[_HI], p[_HIIC], p[_HIID])


@njit(cache=True, inline="always", error_model="numpy")
def mesh_damping_on(m: int, p: np.ndarray) -> float:
    """1 where the mesh damping acts: always (paper, Eqs. 3-5), or in contact only."""
    return 1.0 if (p[_MD] == 0.0 or m != 0) else 0.0


@njit(cache=True, inline="always", error_model="numpy")
def shaft_torque(x: np.ndarray, p: np.ndarray) -> float:
    """K12 theta12 + C12 (omega1 - omega2), the input shaft's torque on the hub."""
    return p[_K12] * x[1] + p[_C12] * (x[4] - x[5])


@njit(cache=True, error_model="numpy")
def hold_torque(x: np.ndarray, a0: float, mode: np.ndarray, p: np.ndarray) -> float:
    """Friction torque that keeps the hub stuck to the flywheel (dtheta01 = 0, hub
    acceleration = flywheel acceleration a0): I1 a0 + T12 - Ts, from Eq. (2)."""
    return p[_I1] * a0 + shaft_torque(x, p) - spring(x[0], mode[STAGE], p)


@njit(cache=True, error_model="numpy")
def rhs(x: np.ndarray, omega0: float, a0: float, mode: np.ndarray, p: np.ndarray,
        dx: np.ndarray) -> None:
    """dx/dt of the 4DOF model in ``mode``, flywheel speed omega0 and acceleration a0."""
    th01, d23, d34, w1, w2, w3, w4 = x[0], x[2], x[3], x[4], x[5], x[6], x[7]
    r_hi, r_ho, r_ui, r_uo = p[_RHI], p[_RHO], p[_RUI], p[_RUO]
    dd23 = r_hi * w2 + r_ho * w3  # Eq. (6) argument, rate
    dd34 = r_ui * w3 + r_uo * w4  # Eq. (7) argument, rate
    t12 = shaft_torque(x, p)
    m23, m34 = mode[MESH23], mode[MESH34]
    f23 = contact_force(d23, m23, p[_KG], p[_B]) + mesh_damping_on(m23, p) * p[_C23] * dd23
    f34 = contact_force(d34, m34, p[_KG], p[_B]) + mesh_damping_on(m34, p) * p[_C34] * dd34
    s = mode[SLIP]
    if s == 0:  # stuck: the hub moves with the flywheel
        dx[0] = 0.0
        dx[4] = a0
    else:
        k = mode[STAGE]
        dth01 = omega0 - w1
        t01 = spring(th01, k, p) + 0.5 * height(k, p) * s + p[_C01] * dth01  # Eq. (1)
        dx[0] = dth01
        dx[4] = (t01 - t12) / p[_I1]  # Eq. (2)
    dx[1] = w1 - w2
    dx[2] = dd23
    dx[3] = dd34
    dx[5] = (t12 - f23 * r_hi - p[_TD3]) / p[_I2]  # Eq. (3)
    dx[6] = (-f23 * r_ho - f34 * r_ui + p[_TD2]) / p[_I3]  # Eq. (4), drag resists omega3 < 0
    dx[7] = (-f34 * r_uo - p[_TD1]) / p[_I4]  # Eq. (5)


@njit(cache=True, error_model="numpy")
def switching(x: np.ndarray, omega0: float, a0: float, mode: np.ndarray, p: np.ndarray,
              g: np.ndarray) -> None:
    """Switching functions, all >= 0 while ``mode`` holds; the one that turns negative
    first says which transition is due: [0, 1] damper region lower / upper bound,
    [2, 3] friction (sliding: dtheta01 keeps its sign; sticking: the holding torque stays
    below +H/2, above -H/2), [4, 5] mesh 2-3 lower / upper bound, [6, 7] mesh 3-4."""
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
        g[2] = s * (omega0 - x[4])
        g[3] = BIG
    lo, hi = contact_bounds(mode[MESH23], p[_B])
    g[4] = x[2] - lo
    g[5] = hi - x[2]
    lo, hi = contact_bounds(mode[MESH34], p[_B])
    g[6] = x[3] - lo
    g[7] = hi - x[3]


@njit(cache=True, error_model="numpy")
def switching_rates(x: np.ndarray, dx: np.ndarray, a0: float, mode: np.ndarray,
                    p: np.ndarray, gd: np.ndarray) -> None:
    """Time derivatives of ``switching`` given dx = rhs(x) (a0 is constant in a step)."""
    gd[0] = dx[0]
    gd[1] = -dx[0]
    s = mode[SLIP]
    if s == 0:
        rate = p[_K12] * (x[4] - x[5]) + p[_C12] * (dx[4] - dx[5])  # of hold_torque
        gd[2] = -rate
        gd[3] = rate
    else:
        gd[2] = s * (a0 - dx[4])
        gd[3] = 0.0
    gd[4] = dx[2]
    gd[5] = -dx[2]
    gd[6] = dx[3]
    gd[7] = -dx[3]


@njit(cache=True, error_model="numpy")
def transition(x: np.ndarray, omega0: float, a0: float, mode: np.ndarray, p: np.ndarray,
               j: int) -> None:
    """Change ``mode`` for the switching function j that reached zero (x at the event).

    The state is put exactly onto the boundary it crossed (a change below the event
    location's error), so that the new mode's switching functions start at >= 0.
    """
    if j <= 1:
        lo, hi = stage_bounds(mode[STAGE], p[_PIC], p[_PID], p[_PIIC], p[_PIID])
        x[0] = lo if j == 0 else hi
        mode[STAGE] += -1 if j == 0 else 1
    elif j <= 3:
        if mode[SLIP] != 0:  # dtheta01 reached 0: stick, or slide on either way
            x[4] = omega0
            mode[SLIP] = slip_after(hold_torque(x, a0, mode, p), height(mode[STAGE], p))
        else:  # the holding torque left +-H/2: slide the way it pushes
            mode[SLIP] = 1 if j == 2 else -1
    else:
        i = 2 if j <= 5 else 3  # state index of delta23, delta34
        m = MESH23 if j <= 5 else MESH34
        lo, hi = contact_bounds(mode[m], p[_B])
        x[i] = lo if j % 2 == 0 else hi
        mode[m] += -1 if j % 2 == 0 else 1


@njit(cache=True, error_model="numpy")
def write_frame(x: np.ndarray, omega0: float, a0: float, mode: np.ndarray, p: np.ndarray,
                row: np.ndarray) -> None:
    """Fill columns theta01..F34 of a frame row from the state and mode."""
    for i in range(NSTATE):
        row[F.THETA01 + i] = x[i]
    k, s = mode[STAGE], mode[SLIP]
    th = 0.5 * height(k, p) * s if s != 0 else hold_torque(x, a0, mode, p)
    row[F.T01] = spring(x[0], k, p) + th  # Ts + TH, Eq. (1)
    row[F.F23] = contact_force(x[2], mode[MESH23], p[_KG], p[_B])
    row[F.F34] = contact_force(x[3], mode[MESH34], p[_KG], p[_B])


@njit(cache=True, inline="always", error_model="numpy")
def metric_state(x: np.ndarray, p: np.ndarray) -> tuple[float, float, float]:
    """(omega1, delta23, delta34): what the metric records need of a state."""
    return x[4], x[2], x[3]


@njit(cache=True, error_model="numpy")
def mode_of(x: np.ndarray, omega0: float, a0: float, p: np.ndarray) -> np.ndarray:
    """The mode a state is in (dtheta01 = 0 exactly: stick or slide, by the holding torque)."""
    mode = np.zeros(NMODE, dtype=np.int64)
    mode[STAGE] = stage_of(x[0], p[_PIC], p[_PID], p[_PIIC], p[_PIID])
    mode[MESH23] = contact_of(x[2], p[_B])
    mode[MESH34] = contact_of(x[3], p[_B])
    dth = omega0 - x[4]
    if dth > 0.0:
        mode[SLIP] = 1
    elif dth < 0.0:
        mode[SLIP] = -1
    else:
        mode[SLIP] = slip_after(hold_torque(x, a0, mode, p), height(mode[STAGE], p))
    return mode


def state_limits(p: DrivelineParams) -> np.ndarray:
    """Bounds beyond which the state is taken as diverged (not physical for any driveline)."""
    th_max = 10.0 * (max(p.phi_I_d + p.phi_II_d, p.phi_I_c + p.phi_II_c) + 0.1)
    d_max = 1e3 * max(p.b, 1e-4)
    w_max = 5e3  # rad/s, ~48 000 rpm
    return np.array([th_max, th_max, d_max, d_max, w_max, w_max, w_max, w_max])


def stable_step(p: DrivelineParams) -> float:
    """Largest RK4 substep (s) with a safety factor 2 inside the stability region.

    Classical RK4 is stable for |h omega| < 2.83 on the imaginary axis. The fastest
    oscillation is the highest linear mode with the stiffest clutch stage (the stopper
    K_III). The dry friction is exact (stick-slip by events), so it adds no stiffness.
    """
    omega = max(_highest_omega(p.replace(K_I=k)) for k in (p.K_I, p.K_II_c, p.K_II_d, p.K_III))
    return 1.4 / omega


def _highest_omega(p: DrivelineParams) -> float:
    """The highest linear natural frequency (rad/s) of stage I, by numpy alone: the mass
    matrix is diagonal, so K v = w^2 M v is the symmetric M^-1/2 K M^-1/2 (the same
    eigenvalue as ``modes`` finds with scipy, to the last digit or one ulp; the stepper so
    imports no scipy)."""
    m, k = linear_matrices(p, "I")
    s = 1.0 / np.sqrt(np.diag(m))
    return float(np.sqrt(max(np.linalg.eigvalsh(k * s[:, None] * s[None, :])[-1], 0.0)))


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
    """theta01 at which the static spring torque Ts equals ``torque`` (N m).

    Ts is monotone and piecewise linear with the preload jumps: the region whose line meets
    ``torque`` inside its bounds; a torque within a preload jump rests on that boundary.
    """
    arr = p.as_array()
    for k in (0, 1, -1, 2, -2):
        lo, hi = stage_bounds(k, p.phi_I_c, p.phi_I_d, p.phi_II_c, p.phi_II_d)
        t_lo = spring(max(lo, -1.0), k, arr)
        t_hi = spring(min(hi, 1.0), k, arr)
        slope = (t_hi - t_lo) / (min(hi, 1.0) - max(lo, -1.0))
        if slope == 0.0:  # a stage without stiffness (K_I = 0): any angle in it holds 0
            if torque == t_lo:
                return float(min(max(0.0, lo), hi))
            continue
        th = max(lo, -1.0) + (torque - t_lo) / slope
        if lo <= th <= hi:
            return float(th)
    return float(p.phi_I_d if torque > 0 else -p.phi_I_c)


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
    # K v = lam M v with M diagonal, as the symmetric standard problem (M^-1/2 K M^-1/2) u =
    # lam u, v = M^-1/2 u: numpy's eigh, so that estimate and the node (the clutch band of
    # their order tracker) need not import scipy.linalg (~0.25 s)
    d = 1.0 / np.sqrt(np.diag(m))
    lam, u = np.linalg.eigh(d[:, None] * k * d[None, :])
    vec = d[:, None] * u
    freqs = np.sqrt(np.clip(lam, 0.0, None)) / (2.0 * np.pi)
    shapes = []
    for j in range(vec.shape[1]):
        v = np.abs(vec[:, j])
        shapes.append(tuple(float(a) for a in np.concatenate([[0.0], v / v.max()])))
    return Modes(stage, tuple(float(f) for f in freqs), tuple(shapes))
