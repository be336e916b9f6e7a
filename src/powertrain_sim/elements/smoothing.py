"""Regularised discontinuities.

The paper smooths every step and sign with tanh(sigma x). Here only the laws that are
really discontinuous use smoothing (the preload jump, the stage-dependent hysteresis height
and the dry-friction sign); piecewise-linear laws stay exact.

The regularisation is the quintic smoothstep S(u) = u^3 (10 - 15 u + 6 u^2), u from 0 to 1
across x in [-w, w], w = 15/8 eps. It has the same slope at x = 0 as tanh(x / eps)
(1/(2 eps) for the step, 1/eps for the sign), is twice continuously differentiable, and
unlike tanh it is exact outside +-w: the smoothing leaves the law untouched a few eps away
from the discontinuity, and costs a few multiplications instead of a transcendental call.
``eps`` is in the units of the argument (rad or rad/s). ``eps == 0`` gives the exact law
(step 1/2, sign 0 at x = 0).
"""

from __future__ import annotations

from .._jit import njit

HALF_WIDTH = 15.0 / 8.0  # w / eps


@njit(cache=True, inline="always", error_model="numpy")
def smooth_step(x: float, eps: float) -> float:
    """u(x): 0 below -w, 1 above +w, quintic smoothstep between (w = 15/8 eps)."""
    w = HALF_WIDTH * eps
    if x >= w:
        return 1.0 if x > 0.0 or w > 0.0 else 0.5
    if x <= -w:
        return 0.0 if x < 0.0 or w > 0.0 else 0.5
    u = 0.5 + 0.5 * x / w
    return u * u * u * (10.0 + u * (-15.0 + 6.0 * u))


@njit(cache=True, inline="always", error_model="numpy")
def smooth_sign(x: float, eps: float) -> float:
    """sgn(x) regularised as 2 u(x) - 1."""
    return 2.0 * smooth_step(x, eps) - 1.0


@njit(cache=True, inline="always", error_model="numpy")
def smooth_step_slope(x: float, eps: float) -> float:
    """du/dx of ``smooth_step``: 30 u^2 (1 - u)^2 du/dx inside +-w, 0 outside (and for eps 0)."""
    w = HALF_WIDTH * eps
    if not -w < x < w:
        return 0.0
    u = 0.5 + 0.5 * x / w
    return 15.0 * u * u * (1.0 - u) * (1.0 - u) / w
