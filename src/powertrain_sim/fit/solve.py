"""Fit free parameters to a recording with a measured hub speed; sigma and identifiability.

Unknowns x_i = p_i / s_i with s_i the base value (1 SI unit where the base is 0), bounds
from the parameter's rule (> 0 or >= 0: x >= 0; the trust-region method of
``scipy.optimize.least_squares`` keeps its iterates strictly inside). It minimises the
features of ``HubFeatures`` (measured minus model hub speed over short windows) from the
base values and from ``STARTS - 1`` starts drawn log-normally about them (``SPREAD``,
seeded), keeping the lowest cost; forward differences of relative step ``DIFF_STEP``.
With ``SensedFeatures`` (the residual through the speed sensors) the unknowns go on with
the features' nuisance unknowns (the blind start's speeds), the starts take a first pass
of relative step ``feats.coarse_step`` (a secant across the kinks of the blind start's
stick-slip, where the fine step stops in a near minimum) and the best is polished with
``DIFF_STEP``. Its cost has many local minima (on the truth bags, 1 to 4 of 9 starts end
in the lowest), so it takes at least ``SENSED_STARTS_BASE`` + 4 n starts (n free; 15 for 3).

Covariance: C = s^2 (J'J)^-1 in x, s^2 = 2 cost / (m - n), with J from central differences
of relative step ``COV_STEP`` (1 %) at the solution: the model is event-driven (stage,
stick-slip and flank switching located exactly), so its features are piecewise smooth
with small jumps at the 0.1 % scale, and a Jacobian taken there measures the jumps rather
than the slope that sets the spread of the estimate (docs/model.md, "Fitting"). With
nuisances, C is over every unknown and the parameters' block is reported (their
uncertainty included); with ``SensedFeatures`` the flywheel sensor's noise adds its own
covariance (``_Problem.input_covariance``, errors in the input), reported apart too.

Identifiability: the singular value decomposition of J (columns relative to the base
values; the nuisances' effect projected out). A direction v with singular value sigma_k
has a one-sigma of s / sigma_k in relative units; above ``max_rel_sigma`` (default 0.2: 20
%, the doubt about an [E] value of the config) it is not identifiable. A column of zeros
is a parameter with no effect; otherwise the weakest direction's largest-weight parameter
is held at its base value, its column dropped and the SVD repeated, until every direction
is identifiable; the rest are then refitted. Each direction is reported (``Combination``):
its parameters and weights, for two parameters the product that alone is fixed (e.g. Kg *
r_hi^2), for weights of one sign and size "a common scale of ...". Parameters with a
weight in one are ``conditional`` (fitted given the held ones), the others
``identifiable``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from dataclasses import fields as _fields

import numpy as np
from scipy.optimize import OptimizeResult, least_squares

from ..params import _CHOICES, DEPRECATED, FIELDS, NON_NEGATIVE, POSITIVE, DrivelineParams, ParamError
from .features import HubFeatures
from .sensed import SensedFeatures

Features = HubFeatures | SensedFeatures

DIFF_STEP = 1e-3
COV_STEP = 1e-2  # relative step of the covariance's Jacobian (docs/model.md: why not smaller)
MAX_REL_SIGMA = 0.2  # a 20 % one-sigma: no better than the doubt about an [E] value
STARTS = 4  # optimiser starts: the base values and 3 drawn about them
SENSED_STARTS_BASE = 3  # a fit through the sensors starts 3 + 4 n times (n free): rugged cost
COARSE_NFEV = 60  # each of its coarse starts stops there (a wandering one took 20 000 runs)
SPREAD = 0.2  # relative one-sigma of the drawn starts
WEIGHT_SHOWN = 0.2  # a parameter is named in a combination above this share of its weight
RULES: dict[str, str] = {f.name: f.metadata["rule"] for f in _fields(DrivelineParams)}


@dataclass(frozen=True)
class Combination:
    """A direction the recording does not fix (relative weights of the parameters)."""

    weights: dict[str, float]  # relative change per unit along the direction
    rel_sigma: float  # one-sigma along it, relative (inf: no effect at all)
    held: tuple[str, ...]  # the parameters held at their base values for it

    @property
    def parameters(self) -> list[str]:
        return list(self.weights)

    def describe(self) -> str:
        w = self.weights
        names = list(w)
        if len(names) == 1:
            if not math.isfinite(self.rel_sigma):
                return f"{names[0]} has no effect on the hub speed"
            return f"{names[0]} is not fixed (one-sigma {self.rel_sigma:.0%} of its value)"
        vals = np.array(list(w.values()))
        if np.all(vals > 0) and vals.min() > 0.7 * vals.max():
            return "a common scale of " + ", ".join(names) + " leaves the hub speed unchanged"
        if len(names) == 2:
            # invariant p1^a1 p2^a2: a . w = 0, a = (w2, -w1), first exponent 1
            a2 = -w[names[0]] / w[names[1]]
            return f"only {names[0]} * {names[1]}^{a2:.3g} is fixed, not each"
        terms = " ".join(f"{v:+.2f} {k}" for k, v in w.items())
        return f"the relative change {terms} leaves the hub speed unchanged"

    def to_json(self) -> dict[str, object]:
        return {"combination": self.describe(), "parameters": self.parameters,
                "weights": self.weights,
                "one_sigma_relative": self.rel_sigma if math.isfinite(self.rel_sigma) else None,
                "held": list(self.held)}


@dataclass
class FitResult:
    base: DrivelineParams
    params: DrivelineParams  # the base with the fitted values
    free: tuple[str, ...]
    fitted: dict[str, float]  # every parameter fitted (identifiable and conditional)
    std: dict[str, float]
    correlation: dict[str, dict[str, float]]
    cost: float
    identifiable: list[str]
    conditional: list[str]  # fitted, but only given the held parameters of a combination
    combinations: list[Combination]
    noise_rms: float  # rad/s, from the residual at the solution
    features: int
    evaluations: int
    window_s: float
    success: bool = True
    message: str = ""
    held: list[str] = field(default_factory=list)
    std_from_input: dict[str, float] = field(default_factory=dict)  # part of std (sensed)
    observation: str = "speed"  # "speed": HubFeatures; "sensor": SensedFeatures
    nuisance: dict[str, float] = field(default_factory=dict)  # fitted along (sensed)

    @property
    def not_identifiable(self) -> list[str]:
        return [n for c in self.combinations for n in c.held]

    def to_json(self) -> dict[str, object]:
        return {"fitted": self.fitted, "std": self.std, "correlation": self.correlation,
                "cost": self.cost, "identifiable": self.identifiable,
                "not_identifiable": self.not_identifiable,
                "conditional": self.conditional,
                "combinations": [c.to_json() for c in self.combinations],
                "base": {n: getattr(self.base, n) for n in self.free},
                "noise_rms_rad_s": self.noise_rms, "features": self.features,
                "window_s": self.window_s, "evaluations": self.evaluations,
                "success": self.success, "message": self.message,
                "observation": self.observation, "std_from_flywheel_sensor": self.std_from_input,
                "nuisance": self.nuisance}


def check_free(names: Sequence[str]) -> tuple[str, ...]:
    """The free names, each once, in order; an unknown or non-numeric one: ParamError."""
    out: list[str] = []
    for n in names:
        if n not in FIELDS:
            raise ParamError(f"--free: unknown parameter '{n}'")
        if n in _CHOICES or n in DEPRECATED:
            raise ParamError(f"--free: '{n}' is not a model parameter that can be fitted")
        if n not in out:
            out.append(n)
    if not out:
        raise ParamError("--free: name at least one parameter")
    return tuple(out)


class _Problem:
    """Unknowns: the active free parameters (relative to their base) then the features'
    nuisance unknowns, if they have any (``SensedFeatures``: the blind start's speeds)."""

    def __init__(self, base: DrivelineParams, feats: Features, free: tuple[str, ...]) -> None:
        self.base, self.feats, self.free = base, feats, free
        v = np.array([getattr(base, n) for n in free])
        self.scale = np.where(np.abs(v) > 0, np.abs(v), 1.0)
        self.x0 = v / self.scale
        self.sensed = isinstance(feats, SensedFeatures)
        if isinstance(feats, SensedFeatures):
            self.nu = np.array(feats.nuisance_start, dtype=np.float64)
            self.nu_lb, self.nu_ub = feats.nuisance_bounds()
        else:
            self.nu, self.nu_lb, self.nu_ub = np.empty(0), np.empty(0), np.empty(0)

    def params(self, x: np.ndarray, active: Sequence[int]) -> DrivelineParams:
        full = self.x0.copy()
        full[list(active)] = x[: len(active)]
        changes: dict[str, float | str] = {}
        for i, n in enumerate(self.free):
            val = float(full[i] * self.scale[i])
            if RULES[n] == POSITIVE:
                val = max(val, 1e-12 * self.scale[i])
            elif RULES[n] == NON_NEGATIVE:
                val = max(val, 0.0)
            changes[n] = val
        return self.base.replace(**changes)

    def fun(self, active: Sequence[int],
            input_change: np.ndarray | None = None) -> Callable[[np.ndarray], np.ndarray]:
        feats, k = self.feats, len(active)
        if isinstance(feats, SensedFeatures):
            return lambda x: feats.residual(self.params(x, active), x[k:], input_change)
        return lambda x: feats.residual(self.params(x, active))

    def bounds(self, active: Sequence[int]) -> tuple[np.ndarray, np.ndarray]:
        return (np.r_[np.zeros(len(active)), self.nu_lb],
                np.r_[np.full(len(active), np.inf), self.nu_ub])

    def jacobian(self, x: np.ndarray, active: Sequence[int],
                 step: float = DIFF_STEP) -> tuple[np.ndarray, np.ndarray]:
        """Central differences of relative step ``step`` (one-sided at a bound), over every
        unknown (``x``: the active parameters, then the nuisances)."""
        f = self.fun(active)
        lb, ub = self.bounds(active)
        r0 = f(x)
        jac = np.empty((r0.size, x.size))
        for j in range(x.size):
            h = step * max(1.0, abs(x[j]))
            xp, xm = x.copy(), x.copy()
            xp[j] = min(x[j] + h, ub[j])
            xm[j] = max(x[j] - h, lb[j])
            jac[:, j] = (f(xp) - f(xm)) / (xp[j] - xm[j])
        return r0, jac

    def input_covariance(self, x: np.ndarray, active: Sequence[int], r0: np.ndarray,
                         jac: np.ndarray) -> np.ndarray | None:
        """The unknowns' covariance from the input's noise (``SensedFeatures.input_noise``):
        each perturbation's residual change mapped by -J^+ (first order), their mean square."""
        if not isinstance(self.feats, SensedFeatures):
            return None
        changes = self.feats.input_noise(x[len(active):])
        if not changes:
            return None
        pinv = np.linalg.pinv(jac)
        dx = np.array([-pinv @ (self.fun(active, du)(x) - r0) for du in changes])
        return dx.T @ dx / len(changes)


def _physical(jac: np.ndarray, k: int) -> np.ndarray:
    """The parameters' columns with the nuisances' effect projected out: what the data fix
    of the parameters whatever the nuisances (its J'J is the Schur complement)."""
    jp, jn = jac[:, :k], jac[:, k:]
    if not jn.size:
        return jp
    return jp - jn @ np.linalg.lstsq(jn, jp, rcond=None)[0]


def _hold(free: tuple[str, ...], active: list[int], jac: np.ndarray, noise: float,
          max_rel_sigma: float) -> list[Combination]:
    """Hold parameters until every direction of the rest is identifiable: a column with no
    effect alone; else the weakest direction of the SVD, holding its largest weight, and
    the SVD again without that column (each direction reported with the one it holds)."""
    cols = list(range(len(active)))
    combos: list[Combination] = []
    norms = np.linalg.norm(jac, axis=0)
    tiny = 1e-10 * max(float(norms.max(initial=0.0)), 1e-300)
    for j in list(cols):
        if norms[j] <= tiny:
            name = free[active[j]]
            combos.append(Combination({name: 1.0}, math.inf, (name,)))
            cols.remove(j)
    while cols:
        _, sv, vt = np.linalg.svd(jac[:, cols], full_matrices=False)
        k = int(np.argmin(sv))
        rel = noise / sv[k] if sv[k] > tiny else math.inf
        if rel <= max_rel_sigma:
            break
        v = vt[k]
        top = int(np.argmax(np.abs(v)))
        scale, sign = float(np.abs(v).max()), float(np.sign(v[top]) or 1.0)
        w = {free[active[cols[j]]]: float(v[j] * sign / scale)
             for j in np.argsort(-np.abs(v)) if abs(v[j]) >= WEIGHT_SHOWN * scale}
        held = free[active[cols[top]]]
        combos.append(Combination(w, rel, (held,)))
        cols.pop(top)
    return combos


def fit(base: DrivelineParams, feats: Features, free: Sequence[str],
        max_rel_sigma: float = MAX_REL_SIGMA, starts: int = STARTS, seed: int = 0,
        spread: float = SPREAD, max_rounds: int = 4, max_nfev: int | None = None) -> FitResult:
    """Fit ``free`` to the recording of ``feats`` from ``base``; see the module doc."""
    names = check_free(free)
    if not max_rel_sigma > 0:
        raise ValueError(f"max_rel_sigma {max_rel_sigma!r}: must be > 0")
    if starts < 1:
        raise ValueError(f"starts {starts!r}: must be >= 1")
    prob = _Problem(base, feats, names)
    active = list(range(len(names)))
    combos: list[Combination] = []
    x = prob.x0.copy()
    rng = np.random.default_rng(seed)
    if prob.sensed:  # a rugged cost: more starts
        starts = max(starts, SENSED_STARTS_BASE + 4 * x.size)
    firsts = [x.copy()] + [x * np.exp(spread * rng.standard_normal(x.size))
                           for _ in range(starts - 1)]
    res: OptimizeResult | None = None
    coarse = feats.coarse_step if isinstance(feats, SensedFeatures) else None
    for r in range(max_rounds):
        if not active:
            break
        k = len(active)
        fun, bounds = prob.fun(active), prob.bounds(active)
        best: OptimizeResult | None = None
        for x_start in (firsts if r == 0 else [x]):
            trial = least_squares(fun, np.r_[np.clip(x_start[active], 1e-9, None), prob.nu],
                                  jac="2-point", bounds=bounds, diff_step=coarse or DIFF_STEP,
                                  x_scale=1.0, method="trf",
                                  max_nfev=COARSE_NFEV if coarse and max_nfev is None else max_nfev)
            if best is None or trial.cost < best.cost:
                best = trial
        assert best is not None
        res = best
        if coarse:  # polished from the best start with the fine step
            res = least_squares(fun, best.x, jac="2-point", bounds=bounds, diff_step=DIFF_STEP,
                                x_scale=1.0, method="trf", max_nfev=max_nfev)
        x[active] = res.x[:k]
        prob.nu = res.x[k:]
        dof = max(1, res.fun.size - res.x.size)
        noise = math.sqrt(2.0 * res.cost / dof)
        _, jac = prob.jacobian(res.x, active, COV_STEP)  # the covariance's own Jacobian
        new = _hold(names, active, _physical(jac, k), noise, max_rel_sigma)
        if not new:
            break
        combos += new
        held_now = {h for c in new for h in c.held}
        for i in active:
            if names[i] in held_now:
                x[i] = prob.x0[i]
        active = [i for i in active if names[i] not in held_now]
    return _result(prob, names, active, x, res, combos, feats)


def _result(prob: _Problem, names: tuple[str, ...], active: list[int], x: np.ndarray,
            res: OptimizeResult | None, combos: list[Combination],
            feats: Features) -> FitResult:
    params = prob.params(x[active], active)
    held = [n for c in combos for n in c.held]
    fitted_names = [names[i] for i in active]
    in_combo = {n for c in combos for n in c.parameters} - set(held)
    fitted = {n: float(getattr(params, n)) for n in fitted_names}
    std: dict[str, float] = {}
    std_input: dict[str, float] = {}
    corr: dict[str, dict[str, float]] = {}
    if res is not None and active:
        k = len(active)  # at the solution, held in place
        xf = np.r_[x[active], prob.nu]
        r, jac = prob.jacobian(xf, active, COV_STEP)
        dof = max(1, r.size - xf.size)
        s2 = float(r @ r) / dof
        full = s2 * np.linalg.pinv(jac.T @ jac)
        from_input = prob.input_covariance(xf, active, r, jac)
        if from_input is not None:
            sd_in = np.sqrt(np.clip(np.diag(from_input)[:k], 0.0, None))
            std_input = {n: float(sd_in[j] * prob.scale[active[j]]) for j, n in enumerate(fitted_names)}
            full = full + from_input
        cov = full[:k, :k]  # the parameters' block: the nuisances' uncertainty included
        sd = np.sqrt(np.clip(np.diag(cov), 0.0, None))
        for j, n in enumerate(fitted_names):
            std[n] = float(sd[j] * prob.scale[active[j]])
        with np.errstate(invalid="ignore", divide="ignore"):
            c = cov / np.outer(sd, sd)
        corr = {a: {b: float(c[i, j]) if math.isfinite(c[i, j]) else 0.0
                    for j, b in enumerate(fitted_names)} for i, a in enumerate(fitted_names)}
        cost, noise = 0.5 * float(r @ r), math.sqrt(s2)
    else:
        r = prob.fun(active)(np.r_[x[active], prob.nu])
        cost, noise = 0.5 * float(r @ r), math.sqrt(float(r @ r) / max(1, r.size))
    return FitResult(
        base=prob.base, params=params, free=names, fitted=fitted, std=std, correlation=corr,
        cost=cost, identifiable=[n for n in fitted_names if n not in in_combo],
        conditional=[n for n in fitted_names if n in in_combo], combinations=combos,
        noise_rms=noise, features=feats.size, evaluations=feats.evaluations,
        window_s=feats.window_s, success=bool(res.success) if res is not None else False,
        message=str(res.message) if res is not None else "every free parameter held",
        held=held, std_from_input=std_input,
        observation="sensor" if prob.sensed else "speed",
        nuisance=dict(zip(feats.nuisance_names if isinstance(feats, SensedFeatures) else [],
                          map(float, prob.nu), strict=True)))
