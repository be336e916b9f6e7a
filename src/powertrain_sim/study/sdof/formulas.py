"""Approximate formulas for a rapid sweep, Eqs. (46)-(48) (EQUATIONS.md Sec. 9).

    Emax = (gamma_a - Th/2) / (2 zeta + sqrt(|alpha| / 2)) + theta_m                   (46)
    Omega_p = sqrt((1 + eta)/2) sqrt(1 - zeta^2) +- sqrt(2 (pi - 1) |alpha| + zeta^2)   (47), (48)

with + for a run-up (47) and - for a run-down (48). The paper's copy leaves the grouping of
(47)-(48) open: "outside" (above, EQUATIONS.md's reading) adds the rate term to the
stiffness-scaled frequency; "inside" scales both terms,
sqrt((1 + eta)/2) (sqrt(1 - zeta^2) +- sqrt(2 (pi - 1) |alpha| + zeta^2)).
``powertrain-sim paper`` measures both against the sweeps (README: the evidence).
"""

from __future__ import annotations

import math

from ...models.sdof import SdofParams

GROUPINGS = ("outside", "inside")


def emax_formula(p: SdofParams, alpha: float) -> float:
    """Eq. (46): peak of the envelope of a sweep at rate alpha (meaningful for
    gamma_a > Th/2; below that the damper sticks and the formula drops below theta_m)."""
    return (p.gamma_a - 0.5 * p.Th) / (2.0 * p.zeta + math.sqrt(0.5 * abs(alpha))) + p.theta_m


def omega_p_formula(p: SdofParams, alpha: float, grouping: str = "outside") -> float:
    """Eqs. (47) (alpha > 0, run-up) and (48) (alpha < 0, run-down): Omega at Emax."""
    if grouping not in GROUPINGS:
        raise ValueError(f"grouping {grouping!r}: must be one of {GROUPINGS}")
    stiffness = math.sqrt(0.5 * (1.0 + p.eta))
    shift = math.copysign(math.sqrt(2.0 * (math.pi - 1.0) * abs(alpha) + p.zeta**2), alpha)
    base = math.sqrt(1.0 - p.zeta**2)
    if grouping == "outside":
        return stiffness * base + shift  # (47)/(48) as EQUATIONS.md reads them
    return stiffness * (base + shift)


def formulas_json(p: SdofParams, alpha: float, grouping: str = "outside") -> dict[str, float]:
    return {"Emax": emax_formula(p, alpha), "Omega_p": omega_p_formula(p, alpha, grouping)}
