"""Table 3 of the paper as data: the SDOF parameter cases (EQUATIONS.md Sec. 6).

``case(n)`` returns the runs of case n as a list of ``SweepCase`` (a NamedTuple):

    params     SdofParams (gamma_a = 0.2, gamma_m = eta, default smoothing)
    alpha      signed sweep rate: > 0 run-up, < 0 run-down
    direction  "up" or "down" (the sign of alpha, spelled out)
    n_max      harmonics of the paper's harmonic balance (Cases 6-9), else None

Cases 1-9 hold one parameter set at |alpha| = 0.001. Cases 10-13 are lists: every member
of the varied parameter (Th, Tp or eta) at every |alpha| of ``ALPHA_GRID`` (the table's
"0 to 0.03"; alpha = 0 is no sweep). Directions: the paper runs Case 6 and 12 up, Case 7
and 13 down, and the others both ways (Figs. 8-14); ``direction`` ("up", "down" or
"both") overrides that.
"""

from __future__ import annotations

from typing import NamedTuple

from ...models.sdof import SdofParams

#: |alpha| of the rapid-sweep study (Figs. 13-17) and of ``powertrain-sim paper``.
ALPHA_GRID: tuple[float, ...] = (0.001, 0.005, 0.01, 0.02, 0.03)
SLOW_ALPHA = 0.001


class SweepCase(NamedTuple):
    params: SdofParams
    alpha: float
    direction: str
    n_max: int | None = None


# case: (eta, Tp, Th, zeta, directions, n_max); a tuple in eta/Tp/Th is the varied list
_TABLE3: dict[int, tuple] = {
    1: (0.1, 0.05, 0.1, 0.015, "both", None),  # all nonlinearities, Figs. 8-10
    2: (1.0, 0.0, 0.0, 0.015, "both", None),  # linear reference
    3: (0.1, 0.0, 0.0, 0.015, "both", None),  # piecewise stiffness only, Fig. 11
    4: (1.0, 0.05, 0.0, 0.015, "both", None),  # preload only
    5: (1.0, 0.0, 0.1, 0.015, "both", None),  # hysteresis only
    6: (0.3, 0.0, 0.0, 0.015, "up", 8),  # HBM, Fig. 12
    7: (0.3, 0.0, 0.0, 0.075, "down", 8),
    8: (1.0, 0.05, 0.0, 0.03, "both", 8),
    9: (1.0, 0.0, 0.1, 0.03, "both", 5),
    10: (1.0, 0.0, (0.0, 0.05, 0.1), 0.03, "both", None),  # Emax vs hysteresis, Figs. 13, 16
    11: (1.0, (0.0, 0.025, 0.05), 0.0, 0.03, "both", None),  # preload, Fig. 14
    12: ((0.1, 0.3, 0.5, 1.0), 0.0, 0.0, 0.015, "up", None),  # stiffness, Figs. 15, 17
    13: ((0.1, 0.3, 0.5, 1.0), 0.0, 0.0, 0.075, "down", None),
}
CASES: tuple[int, ...] = tuple(_TABLE3)


def _members(value: float | tuple) -> tuple[float, ...]:
    return value if isinstance(value, tuple) else (value,)


def case(n: int, direction: str | None = None) -> list[SweepCase]:
    """The runs of Table 3's case n (see module doc); direction: up, down, both or None."""
    if n not in _TABLE3:
        raise ValueError(f"case {n}: Table 3 has cases {CASES[0]}-{CASES[-1]}")
    eta, tp, th, zeta, dirs, n_max = _TABLE3[n]
    dirs = direction or dirs
    if dirs not in ("up", "down", "both"):
        raise ValueError(f"direction {dirs!r}: must be up, down or both")
    signs = {"up": (1.0,), "down": (-1.0,), "both": (1.0, -1.0)}[dirs]
    alphas = ALPHA_GRID if n >= 10 else (SLOW_ALPHA,)
    runs = []
    for sign in signs:
        for e in _members(eta):
            for p in _members(tp):
                for h in _members(th):
                    for a in alphas:
                        runs.append(SweepCase(SdofParams(eta=e, Tp=p, Th=h, zeta=zeta),
                                              sign * a, "up" if sign > 0 else "down", n_max))
    return runs
