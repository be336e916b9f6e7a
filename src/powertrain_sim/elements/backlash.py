"""Gear mesh with backlash, Eqs. (6)-(7).

``delta`` is the relative displacement along the line of action (m), e.g.
delta23 = theta2 r_hi + theta3 r_ho for the external headset pair. The pair is in
contact on the + flank for delta > b/2 and on the - flank for delta < -b/2; inside the
band it transmits nothing. The law is continuous and piecewise linear: kept exact.
"""

from __future__ import annotations

import numpy as np

from .._jit import njit


@njit(cache=True, inline="always", error_model="numpy")
def mesh_force(delta: float, Kg: float, b: float) -> float:
    """Elastic mesh force (N): Kg (delta -+ b/2) outside the dead band, 0 inside."""
    half = 0.5 * b
    if delta > half:
        return Kg * (delta - half)
    if delta < -half:
        return Kg * (delta + half)
    return 0.0


@njit(cache=True, inline="always", error_model="numpy")
def departure(delta: float, flank: float, b: float) -> float:
    """Deviation (m) from the nominal flank when the pair has left it, else 0.

    ``flank`` is +1 for a pair nominally on its +b/2 flank (headset, 2-3) and -1 for one
    on -b/2 (unloaded, 3-4). Contact is lost when delta < b/2 (resp. > -b/2); the value is
    then delta - delta_c, the (delta_loss - delta_c) of Eqs. (8)-(9).
    """
    dev = delta - 0.5 * b * flank
    if (flank > 0.0 and dev < 0.0) or (flank < 0.0 and dev > 0.0):
        return dev
    return 0.0


@njit(cache=True, error_model="numpy")
def contact_loss(delta: np.ndarray, flank: float, b: float) -> np.ndarray:
    """``departure`` over an array of delta."""
    out = np.empty(delta.shape[0])
    for i in range(delta.shape[0]):
        out[i] = departure(delta[i], flank, b)
    return out
