"""Multi-staged, asymmetric clutch damper with preload and hysteresis, Eq. (1).

Argument theta01 = theta0 - theta1 (rad), flywheel minus clutch hub; theta01 > 0 is the
drive side, < 0 the coast side. Torque (N m) acts on the hub in the + direction.

Stages (drive side; coast is the mirror with _c values and -Tp):
  I    0 < theta01 < phi_I_d                  Ts = K_I theta01
  II   phi_I_d < theta01 < phi_I_d + phi_II_d Ts = K_I phi_I_d + Tp + K_II_d (theta01 - phi_I_d)
  III  beyond                                 slope K_III (stopper)

The spring law is written as K_I theta01 plus ramps at each boundary, so it is exactly
piecewise linear and continuous; only the preload jump Tp is smoothed (scale eps_th, rad).
Hysteresis, Eq. (1h): TH = H/2 sgn(dtheta01) with H = H_I in stage I, H_II_c / H_II_d in
stages II and III; its stage selection uses the same smoothed steps as the preload, and the
sign is smoothed with eps_om (rad/s).
"""

from __future__ import annotations

from .._jit import njit
from .smoothing import smooth_sign, smooth_step


@njit(cache=True, inline="always", error_model="numpy")
def _ramp(x: float) -> float:
    return x if x > 0.0 else 0.0


@njit(cache=True, inline="always", error_model="numpy")
def _steps(theta01: float, phi_I_c: float, phi_I_d: float, eps_th: float) -> tuple:
    """Distances past the I/II boundaries and their smoothed steps, shared by Ts and TH."""
    up = theta01 - phi_I_d  # > 0: drive stage II or beyond
    dn = -theta01 - phi_I_c  # > 0: coast stage II or beyond
    return up, dn, smooth_step(up, eps_th), smooth_step(dn, eps_th)


@njit(cache=True, inline="always", error_model="numpy")
def _spring(theta01, up, dn, s_d, s_c, K_I, K_II_c, K_II_d, K_III, phi_II_c, phi_II_d, Tp):
    ts = K_I * theta01
    ts += (K_II_d - K_I) * _ramp(up) + (K_III - K_II_d) * _ramp(up - phi_II_d)
    ts -= (K_II_c - K_I) * _ramp(dn) + (K_III - K_II_c) * _ramp(dn - phi_II_c)
    return ts + Tp * (s_d - s_c)  # preload jump, Eq. (1e)-(1f)


@njit(cache=True, inline="always", error_model="numpy")
def _hysteresis(dtheta01, s_d, s_c, H_I, H_II_c, H_II_d, eps_om):
    h = H_I + (H_II_d - H_I) * s_d + (H_II_c - H_I) * s_c  # loop height of the stage, Eq. (1h)
    return 0.5 * h * smooth_sign(dtheta01, eps_om)


@njit(cache=True, error_model="numpy")
def spring_torque(
    theta01: float,
    K_I: float, K_II_c: float, K_II_d: float, K_III: float,
    phi_I_c: float, phi_I_d: float, phi_II_c: float, phi_II_d: float,
    Tp: float, eps_th: float,
) -> float:
    """Ts(theta01), Eqs. (1a)-(1g)."""
    up, dn, s_d, s_c = _steps(theta01, phi_I_c, phi_I_d, eps_th)
    return _spring(theta01, up, dn, s_d, s_c, K_I, K_II_c, K_II_d, K_III, phi_II_c, phi_II_d, Tp)


@njit(cache=True, error_model="numpy")
def hysteresis_torque(
    theta01: float, dtheta01: float,
    phi_I_c: float, phi_I_d: float,
    H_I: float, H_II_c: float, H_II_d: float,
    eps_th: float, eps_om: float,
) -> float:
    """TH(theta01, dtheta01), Eq. (1h): half the loop height of the active stage."""
    _, _, s_d, s_c = _steps(theta01, phi_I_c, phi_I_d, eps_th)
    return _hysteresis(dtheta01, s_d, s_c, H_I, H_II_c, H_II_d, eps_om)


@njit(cache=True, inline="always", error_model="numpy")
def damper_torque(
    theta01: float, dtheta01: float,
    K_I: float, K_II_c: float, K_II_d: float, K_III: float,
    phi_I_c: float, phi_I_d: float, phi_II_c: float, phi_II_d: float,
    Tp: float, H_I: float, H_II_c: float, H_II_d: float,
    eps_th: float, eps_om: float,
) -> float:
    """T01 = Ts + TH, Eq. (1), with the stage steps computed once."""
    up, dn, s_d, s_c = _steps(theta01, phi_I_c, phi_I_d, eps_th)
    ts = _spring(theta01, up, dn, s_d, s_c, K_I, K_II_c, K_II_d, K_III, phi_II_c, phi_II_d, Tp)
    return ts + _hysteresis(dtheta01, s_d, s_c, H_I, H_II_c, H_II_d, eps_om)


@njit(cache=True, error_model="numpy")
def damper_stage(theta01: float, phi_I_c: float, phi_I_d: float,
                 phi_II_c: float, phi_II_d: float) -> int:
    """Active stage, signed by side: 1, 2, 3 on the drive side, -1 (stage I coast), -2, -3."""
    if theta01 >= 0.0:
        if theta01 <= phi_I_d:
            return 1
        return 2 if theta01 <= phi_I_d + phi_II_d else 3
    if theta01 >= -phi_I_c:
        return -1
    return -2 if theta01 >= -phi_I_c - phi_II_c else -3
