"""Dimensionless SDOF clutch-mode model, Eqs. (20)-(23) (EQUATIONS.md Sec. 6).

    theta'' + 2 zeta theta' + T(theta, theta') = gamma_m + gamma_a sin(psi(t))     (20)
    T = T1 + T2 + T3                                                                (21)
    T1 = theta + (1 - eta)/2 (|theta - 1| - |theta + 1|)   stiffness eta inside |theta| < 1
    T2 = Tp (sgn(theta - 1) + sgn(theta + 1)) / 2            preload jump at +-1     (22)
    T3 = Th/2 sgn(theta')                                    hysteresis              (23)

Scalings: time by the clutch mode omega1 (stage II stiffness, unit inertia), angle by the
stage-I/II boundary phi, so phi = 1 and omega1 = 1. The operating point is
theta_m = gamma_m / eta = 1 (gamma_m = eta). The excitation's instantaneous frequency is
Omega(t) = Omega0 + alpha t (alpha > 0 run-up, < 0 run-down).

T is the vehicle damper law of ``elements.damper`` (not a copy) with K_I = eta,
K_II = K_III = 1, symmetric boundaries phi_I = 1, no stopper, and one hysteresis height Th
in every stage: T1 + T2 is ``spring_torque`` and T3 ``hysteresis_torque``.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from .._jit import njit
from ..elements.damper import damper_torque, hysteresis_torque, spring_torque
from ..elements.smoothing import smooth_step_slope

NO_STOPPER = math.inf  # stage-II travel: the SDOF damper has no third stage


@dataclass(frozen=True)
class SdofParams:
    """Dimensionless SDOF parameters (Table 3 names).

    eta: stage-I / stage-II stiffness ratio, 0 < eta <= 1 (1: linear spring).
    Tp: preload jump at theta = +-1 (>= 0). Th: hysteresis loop height (>= 0).
    gamma_a: excitation amplitude (> 0). zeta: viscous damping ratio (>= 0).
    eps_theta, eps_dtheta: half-scales of the smoothed preload step and friction sign
    (``elements.smoothing``; 0 = exact laws, for the harmonic balance's AFT).
    """

    eta: float
    Tp: float = 0.0
    Th: float = 0.0
    gamma_a: float = 0.2
    zeta: float = 0.015
    eps_theta: float = 1e-3
    eps_dtheta: float = 1e-3

    def __post_init__(self) -> None:
        for name, value in asdict(self).items():
            if not (isinstance(value, int | float) and math.isfinite(value)):
                raise ValueError(f"{name} = {value!r}: must be a finite number")
        if not 0 < self.eta <= 1:
            raise ValueError(f"eta = {self.eta}: must be in (0, 1]")
        if self.gamma_a <= 0:
            raise ValueError(f"gamma_a = {self.gamma_a}: must be > 0")
        for name in ("Tp", "Th", "zeta", "eps_theta", "eps_dtheta"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name} = {getattr(self, name)}: must be >= 0")

    @property
    def gamma_m(self) -> float:
        """Mean torque putting the operating point at theta_m = 1."""
        return self.eta

    @property
    def theta_m(self) -> float:
        """The mean angle the SDOF oscillates about: the I/II stage boundary (1 in units of phi)."""
        return 1.0

    def vector(self) -> np.ndarray:
        """Packed for the compiled functions: eta, Tp, Th, gamma_a, zeta, eps_th, eps_om."""
        return np.array([self.eta, self.Tp, self.Th, self.gamma_a, self.zeta,
                         self.eps_theta, self.eps_dtheta])


@njit(cache=True, inline="always", error_model="numpy")
def restoring(theta: float, dtheta: float, p: np.ndarray) -> float:
    """T(theta, theta') = T1 + T2 + T3, Eqs. (21)-(23)."""
    return damper_torque(theta, dtheta, p[0], 1.0, 1.0, 1.0, 1.0, 1.0, NO_STOPPER, NO_STOPPER,
                         p[1], p[2], p[2], p[2], p[5], p[6])


@njit(cache=True, error_model="numpy")
def spring(theta: float, p: np.ndarray) -> float:
    """T1 + T2: the elastic part (piecewise stiffness and preload)."""
    return spring_torque(theta, p[0], 1.0, 1.0, 1.0, 1.0, 1.0, NO_STOPPER, NO_STOPPER, p[1], p[5])


@njit(cache=True, error_model="numpy")
def friction(theta: float, dtheta: float, p: np.ndarray) -> float:
    """T3: the hysteresis (dry friction) part."""
    return hysteresis_torque(theta, dtheta, 1.0, 1.0, p[2], p[2], p[2], p[5], p[6])


@njit(cache=True, inline="always", error_model="numpy")
def acceleration(theta: float, dtheta: float, psi: float, p: np.ndarray) -> float:
    """theta'' of Eq. (20) at excitation phase psi (``rhs`` and the tuple-state sweep)."""
    return p[0] + p[3] * math.sin(psi) - 2.0 * p[4] * dtheta - restoring(theta, dtheta, p)


@njit(cache=True, error_model="numpy")
def rhs(x: np.ndarray, psi: float, p: np.ndarray, dx: np.ndarray) -> None:
    """dx/dt for x = (theta, theta') at excitation phase psi, Eq. (20); writes into dx."""
    dx[0] = x[1]
    dx[1] = acceleration(x[0], x[1], psi, p)


@njit(cache=True, inline="always", error_model="numpy")
def restoring_slopes(theta: float, dtheta: float, p: np.ndarray) -> tuple[float, float]:
    """(dT/dtheta, dT/dtheta') of ``restoring``: the diagonals of the HBM Jacobian, Eqs. (39)-(41).

    dT1/dtheta = eta inside |theta| < 1, 1 outside; T2 = Tp (u(theta - 1) - u(-theta - 1)) gives
    Tp (u'(theta - 1) + u'(-theta - 1)); T3 = Th/2 (2 u(theta') - 1) gives Th u'(theta').
    """
    k = p[0] if abs(theta) < 1.0 else 1.0
    k += p[1] * (smooth_step_slope(theta - 1.0, p[5]) + smooth_step_slope(-theta - 1.0, p[5]))
    return k, p[2] * smooth_step_slope(dtheta, p[6])
