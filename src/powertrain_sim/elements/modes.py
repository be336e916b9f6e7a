"""The discontinuous laws exactly, as functions of a discrete mode (no smoothing).

An event-driven integrator keeps, besides the state, the mode of each nonsmooth element:
between events every law is one smooth (here linear) expression of the state, continued
beyond its region's bounds, and a mode changes only where a switching function crosses
zero (located in time, then the integration restarts in the new mode).

Clutch damper, Eq. (1): ``stage`` k = 0 stage I, +1 / -1 drive / coast stage II,
+2 / -2 stage III (stopper). Its spring law, Eqs. (1a)-(1g), is that region's straight
line, the preload jump Tp included at the I/II boundaries; its hysteresis height H of
Eq. (1h) is H_I in stage I, H_II_d / H_II_c beyond.
Dry friction, Eq. (1h): ``slip`` +1 / -1 is sliding with sgn(dtheta01) = +-1 (friction
torque +-H/2 on the hub), 0 is sticking (dtheta01 = 0, the friction torque is whatever
holds the hub to the flywheel, as long as it stays within +-H/2).
Gear mesh, Eqs. (6)-(7): ``contact`` +1 / -1 on the +b/2 / -b/2 flank, 0 in the gap.
"""

from __future__ import annotations

from .._jit import njit

BIG = 1e300  # a bound that is never reached


@njit(cache=True, inline="always", error_model="numpy")
def stage_bounds(k: int, phi_I_c: float, phi_I_d: float, phi_II_c: float,
                 phi_II_d: float) -> tuple[float, float]:
    """theta01 interval (rad) of damper region k."""
    if k == 0:
        return -phi_I_c, phi_I_d
    if k == 1:
        return phi_I_d, phi_I_d + phi_II_d
    if k >= 2:
        return phi_I_d + phi_II_d, BIG
    if k == -1:
        return -phi_I_c - phi_II_c, -phi_I_c
    return -BIG, -phi_I_c - phi_II_c


@njit(cache=True, inline="always", error_model="numpy")
def stage_of(theta01: float, phi_I_c: float, phi_I_d: float, phi_II_c: float,
             phi_II_d: float) -> int:
    """Region k of theta01 (a boundary belongs to the inner region)."""
    if theta01 > phi_I_d:
        return 1 if theta01 <= phi_I_d + phi_II_d else 2
    if theta01 < -phi_I_c:
        return -1 if theta01 >= -phi_I_c - phi_II_c else -2
    return 0


@njit(cache=True, inline="always", error_model="numpy")
def stage_spring(theta01: float, k: int, K_I: float, K_II_c: float, K_II_d: float,
                 K_III: float, phi_I_c: float, phi_I_d: float, phi_II_c: float,
                 phi_II_d: float, Tp: float) -> float:
    """Ts of region k, Eqs. (1a)-(1g): the region's line (continued past its bounds)."""
    if k == 0:
        return K_I * theta01
    if k > 0:
        t2 = K_I * phi_I_d + Tp  # preload jump at the drive I/II boundary, Eq. (1e)
        if k == 1:
            return t2 + K_II_d * (theta01 - phi_I_d)
        return t2 + K_II_d * phi_II_d + K_III * (theta01 - phi_I_d - phi_II_d)
    t2 = -K_I * phi_I_c - Tp  # coast side, Eq. (1f)
    if k == -1:
        return t2 + K_II_c * (theta01 + phi_I_c)
    return t2 - K_II_c * phi_II_c + K_III * (theta01 + phi_I_c + phi_II_c)


@njit(cache=True, inline="always", error_model="numpy")
def stage_height(k: int, H_I: float, H_II_c: float, H_II_d: float) -> float:
    """Hysteresis loop height H of region k, Eq. (1h) (stage III keeps stage II's)."""
    if k == 0:
        return H_I
    return H_II_d if k > 0 else H_II_c


@njit(cache=True, inline="always", error_model="numpy")
def contact_of(delta: float, b: float) -> int:
    """Contact state of a mesh at delta (m): +1, -1 on a flank, 0 in the gap (edges: gap)."""
    half = 0.5 * b
    if delta > half:
        return 1
    if delta < -half:
        return -1
    return 0


@njit(cache=True, inline="always", error_model="numpy")
def contact_bounds(m: int, b: float) -> tuple[float, float]:
    """delta interval (m) of contact state m."""
    half = 0.5 * b
    if m > 0:
        return half, BIG
    if m < 0:
        return -BIG, -half
    return -half, half


@njit(cache=True, inline="always", error_model="numpy")
def contact_force(delta: float, m: int, Kg: float, b: float) -> float:
    """Elastic mesh force of contact state m, Eqs. (6)-(7) (continued past the edge)."""
    if m > 0:
        return Kg * (delta - 0.5 * b)
    if m < 0:
        return Kg * (delta + 0.5 * b)
    return 0.0


@njit(cache=True, inline="always", error_model="numpy")
def slip_after(th_req: float, height: float) -> int:
    """Friction mode once dtheta01 = 0: stick if the torque that holds the hub to the
    flywheel, ``th_req`` (N m), is within +-H/2, else slide the way it pushes."""
    half = 0.5 * height
    if th_req > half:
        return 1
    if th_req < -half:
        return -1
    return 0
