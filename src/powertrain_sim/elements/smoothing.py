"""Regularised discontinuities.

The paper smooths every step and sign with tanh(sigma x). Here only the laws that are
really discontinuous use it (the preload jump, the stage-dependent hysteresis height and
the dry-friction sign); piecewise-linear laws stay exact. The smoothing scale ``eps`` is in
the units of the argument (rad or rad/s): the step goes from 12 % to 88 % over +-eps.
``eps == 0`` gives the exact (discontinuous) law, with the value 1/2 (step) or 0 (sign) at 0.
Beyond |x| > 20 eps tanh is +-1 to double precision (1 - tanh(20) < 1e-17): the limit is
returned there without calling tanh, bit-identical and cheaper.
"""

from __future__ import annotations

import math

from numba import njit

_SATURATED = 20.0


@njit(cache=True, inline="always", error_model="numpy")
def smooth_step(x: float, eps: float) -> float:
    """u(x) ~ (1 + tanh(x / eps)) / 2."""
    if x > _SATURATED * eps:
        return 1.0
    if x < -_SATURATED * eps:
        return 0.0
    if eps > 0.0:
        return 0.5 + 0.5 * math.tanh(x / eps)
    if x > 0.0:
        return 1.0
    return 0.0 if x < 0.0 else 0.5


@njit(cache=True, inline="always", error_model="numpy")
def smooth_sign(x: float, eps: float) -> float:
    """sgn(x) ~ tanh(x / eps)."""
    if x > _SATURATED * eps:
        return 1.0
    if x < -_SATURATED * eps:
        return -1.0
    if eps > 0.0:
        return math.tanh(x / eps)
    if x > 0.0:
        return 1.0
    return -1.0 if x < 0.0 else 0.0
