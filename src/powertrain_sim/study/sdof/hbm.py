"""Harmonic balance of the SDOF clutch mode for a slowly varying sweep, Eqs. (24)-(45).

With tau = alpha t frozen (24), the response at the instantaneous excitation frequency
W = Omega0 + tau is taken periodic, theta(v) = Theta0 + sum_n a_n sin(n v) + b_n cos(n v),
v = W t, n = 1..n_max (26). Unknowns Theta = [Theta0, a1, b1, a2, b2, ...] (2 n_max + 1).

Collocation/AFT (30)-(36): N points v_j = 2 pi j / N of one period; Xi has the columns
1, sin v, cos v, sin 2v, cos 2v, ... (32), so theta_j = (Xi Theta)_j, and Xi^+ (its
pseudo-inverse, here the DFT) maps the sampled T back to Fourier coefficients.

Signs of Lambda and Gamma (33a-b), derived here because the copy lost them: d/dv sin(nv) =
n cos(nv) and d/dv cos(nv) = -n sin(nv), so d/dv of a_n sin + b_n cos is (-n b_n) sin +
(n a_n) cos. On the pair (a_n, b_n) the derivative matrix is therefore

    Lambda_n = [[0, -n], [n, 0]],      Gamma_n = Lambda_n^2 = [[-n^2, 0], [0, -n^2]],

and 0 for the mean. With d/dt = W d/dv (34): theta' = W Xi Lambda Theta and
theta'' = W^2 Xi Gamma Theta. The residual of Eq. (20) in coefficients (38):

    R = E - W^2 Gamma Theta - 2 zeta W Lambda Theta - Xi^+ T(Xi Theta, W Xi Lambda Theta),

E = [gamma_m, gamma_a, 0, ...] (35; excitation gamma_a sin v, zero phase). Its Jacobian
(39)-(41), the chain rule through both arguments of T (the paper writes the theta term only;
the hysteresis needs the velocity term too):

    J = -W^2 Gamma - 2 zeta W Lambda - Xi^+ (diag(dT/dtheta) Xi + W diag(dT/dtheta') Xi Lambda)

and dR/dW = -2 W Gamma Theta - 2 zeta Lambda Theta - Xi^+ (dT/dtheta' * Xi Lambda Theta) for
the continuation. Newton-Raphson (42)-(43) solves R = 0 at one W; pseudo-arclength
continuation in (Theta, W) follows the branch through its turning points. The envelope is
Eq. (45): E = Theta0 + sqrt(sum a_n^2 + b_n^2).

The preload step and the friction sign are smoothed (``elements.smoothing``) with half-scales
``HbmOptions.eps_theta`` / ``eps_dtheta``, wide enough that the N collocation points resolve
the transition: the sampled residual is then smooth in Theta and Newton converges
quadratically. The piecewise-linear stiffness needs no smoothing (T1 is continuous).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from ..._jit import njit
from ...models.sdof import SdofParams, restoring, restoring_slopes
from .sweep import STEPS_PER_PERIOD, steady_state


class HbmError(ValueError):
    """Newton or the continuation did not converge (at frequency ``omega``)."""

    def __init__(self, message: str, omega: float) -> None:
        super().__init__(message)
        self.omega = omega


@dataclass(frozen=True)
class HbmOptions:
    """Discretisation and solver settings.

    n_max: harmonics besides the mean. n_points: N, collocation points per period (DFT size).
    eps_theta, eps_dtheta: smoothing half-scales of the preload step and friction sign used by
    the balance (they replace those of the SdofParams). tol: Newton stops at max|R| < tol.
    ds: first arclength step; ds_max: the largest.
    """

    n_max: int = 8
    n_points: int = 8192
    eps_theta: float = 0.005
    eps_dtheta: float = 0.005
    tol: float = 1e-10
    max_iter: int = 60
    ds: float = 0.01
    ds_max: float = 0.05

    def __post_init__(self) -> None:
        if not (isinstance(self.n_max, int) and 1 <= self.n_max <= 64):
            raise ValueError(f"n_max = {self.n_max!r}: must be an integer in 1..64")
        if not (isinstance(self.n_points, int) and self.n_points >= 4 * self.n_max + 2):  # 2x unknowns
            raise ValueError(f"n_points = {self.n_points!r}: must be an integer >= 4 n_max + 2")
        for name in ("eps_theta", "eps_dtheta"):
            if not (math.isfinite(getattr(self, name)) and getattr(self, name) >= 0):
                raise ValueError(f"{name} = {getattr(self, name)}: must be >= 0")
        for name in ("tol", "ds", "ds_max"):
            if not (math.isfinite(getattr(self, name)) and getattr(self, name) > 0):
                raise ValueError(f"{name} = {getattr(self, name)}: must be > 0")


@dataclass(frozen=True)
class HbmPoint:
    """One periodic solution: frequency W, coefficients [Theta0, a1, b1, ...], max |R|."""

    omega: float
    coefficients: tuple[float, ...]
    residual: float

    @property
    def mean(self) -> float:
        return self.coefficients[0]

    @property
    def amplitudes(self) -> tuple[float, ...]:
        """sqrt(a_n^2 + b_n^2), n = 1..n_max."""
        c = np.asarray(self.coefficients[1:])
        return tuple(float(a) for a in np.hypot(c[0::2], c[1::2]))

    @property
    def envelope(self) -> float:
        """Eq. (45): Theta0 + sqrt(sum_n a_n^2 + b_n^2)."""
        return self.mean + math.sqrt(sum(a * a for a in self.amplitudes))

    def to_json(self) -> dict:
        return {"Omega": self.omega, "E": self.envelope, "mean": self.mean,
                "amplitudes": list(self.amplitudes), "residual": self.residual}


@dataclass(frozen=True)
class Fold:
    """A turning point of the branch (dW/ds changes sign), interpolated between two points."""

    omega: float
    envelope: float

    def to_json(self) -> dict:
        return {"Omega": self.omega, "E": self.envelope}


@dataclass(frozen=True)
class Branch:
    """A branch traced by pseudo-arclength continuation, points in arclength order."""

    points: tuple[HbmPoint, ...]
    folds: tuple[Fold, ...]

    @property
    def omega(self) -> np.ndarray:
        return np.array([q.omega for q in self.points])

    @property
    def envelope(self) -> np.ndarray:
        return np.array([q.envelope for q in self.points])


@dataclass(frozen=True)
class HbmResult:
    """What ``hbm`` prints: solutions at the requested frequencies and the branch's folds."""

    params: SdofParams
    options: HbmOptions
    direction: str
    points: tuple[HbmPoint, ...]
    folds: tuple[Fold, ...]

    def to_json(self) -> dict:
        p = self.params
        return {"eta": p.eta, "Tp": p.Tp, "Th": p.Th, "gamma_a": p.gamma_a, "zeta": p.zeta,
                "n_max": self.options.n_max, "n_points": self.options.n_points,
                "eps_theta": self.options.eps_theta, "eps_dtheta": self.options.eps_dtheta,
                "direction": self.direction, "folds": [f.to_json() for f in self.folds],
                "points": [q.to_json() for q in self.points]}


@njit(cache=True, error_model="numpy")
def _sample_restoring(theta: np.ndarray, dtheta: np.ndarray, p: np.ndarray) -> tuple:
    """T, dT/dtheta, dT/dtheta' at the collocation points (the 'alternating' step of AFT)."""
    n = theta.size
    t = np.empty(n)
    k = np.empty(n)
    c = np.empty(n)
    for j in range(n):
        t[j] = restoring(theta[j], dtheta[j], p)
        k[j], c[j] = restoring_slopes(theta[j], dtheta[j], p)
    return t, k, c


class Balance:
    """The discretised balance R(Theta, W) of one parameter set, with its derivatives."""

    def __init__(self, params: SdofParams, options: HbmOptions) -> None:
        self.params = replace(params, eps_theta=options.eps_theta, eps_dtheta=options.eps_dtheta)
        self.options = options
        nm, n = options.n_max, options.n_points
        self.size = 2 * nm + 1
        v = 2.0 * np.pi * np.arange(n) / n
        harm = np.arange(1, nm + 1)
        xi = np.ones((n, self.size))
        xi[:, 1::2] = np.sin(np.outer(v, harm))  # Eq. (32)
        xi[:, 2::2] = np.cos(np.outer(v, harm))
        self.xi = xi
        self.xi_pinv = np.linalg.pinv(xi)  # = diag(1/N, 2/N, ...) Xi^T on the uniform grid
        lam = np.zeros((self.size, self.size))
        lam[2 * harm - 1, 2 * harm] = -harm  # Eq. (33a), signs derived in the module docstring
        lam[2 * harm, 2 * harm - 1] = harm
        self.lam = lam
        self.gamma = lam @ lam  # Eq. (33b): diag(0, -1, -1, -4, -4, ...)
        self.xi_lam = xi @ lam
        self.excitation = np.zeros(self.size)
        self.excitation[0], self.excitation[1] = self.params.gamma_m, self.params.gamma_a  # (35)
        self._p = self.params.vector()

    def _terms(self, coef: np.ndarray, omega: float) -> tuple:
        """T, dT/dtheta, dT/dtheta' at the points, and theta(v)' = d theta / dv there."""
        slope = self.xi_lam @ coef
        t, k, c = _sample_restoring(self.xi @ coef, omega * slope, self._p)
        return t, k, c, slope

    def residual(self, coef: np.ndarray, omega: float) -> np.ndarray:
        """R(Theta, W), Eq. (38)."""
        t = self._terms(coef, omega)[0]
        lin = omega * omega * self.gamma + 2.0 * self.params.zeta * omega * self.lam
        return self.excitation - lin @ coef - self.xi_pinv @ t

    def jacobian(self, coef: np.ndarray, omega: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(R, dR/dTheta (39)-(41), dR/dW) at (Theta, W)."""
        t, k, c, slope = self._terms(coef, omega)
        zeta = self.params.zeta
        lin = omega * omega * self.gamma + 2.0 * zeta * omega * self.lam
        r = self.excitation - lin @ coef - self.xi_pinv @ t
        jac = -lin - self.xi_pinv @ (k[:, None] * self.xi + omega * c[:, None] * self.xi_lam)
        d_omega = (-2.0 * omega * self.gamma - 2.0 * zeta * self.lam) @ coef
        d_omega -= self.xi_pinv @ (c * slope)
        return r, jac, d_omega

    def settled_guess(self, omega: float) -> np.ndarray:
        """Fourier coefficients of the response the ODE (20) settles to at the fixed W, from rest
        at theta_m (``sweep.steady_state``, the sweeps' compiled RK4 and settling time): the
        stable solution a long dwell at W gives. One period is sampled at the N points."""
        n = self.options.n_points
        every = max(1, math.ceil(STEPS_PER_PERIOD / n))  # at least the sweeps' steps per period
        h = 2.0 * math.pi / (omega * n * every) * (1.0 + 1e-9)  # n steps of `every` per period
        _, theta = steady_state(self.params, omega, 1, h=h, record_every=every)
        return self.xi_pinv @ np.roll(theta, 1)  # samples at v_1 .. v_N = 2 pi: last is v_0

    def point(self, coef: np.ndarray, omega: float) -> HbmPoint:
        res = float(np.max(np.abs(self.residual(coef, omega))))
        return HbmPoint(float(omega), tuple(float(x) for x in coef), res)


def newton(bal: Balance, omega: float, guess: np.ndarray | None = None) -> np.ndarray:
    """Theta with max|R(Theta, W)| < tol: Newton-Raphson (42), damped by halving the step until
    |R|_2 decreases (the Newton step is a descent direction of |R|_2^2)."""
    coef = bal.settled_guess(omega) if guess is None else np.array(guess, dtype=float)
    opts = bal.options
    r = bal.residual(coef, omega)
    for _ in range(opts.max_iter):
        if np.max(np.abs(r)) < opts.tol:
            return coef
        _, jac, _ = bal.jacobian(coef, omega)
        step = np.linalg.solve(jac, -r)
        norm2 = r @ r
        lam = 1.0
        while True:
            trial = coef + lam * step
            r_trial = bal.residual(trial, omega)
            if r_trial @ r_trial <= (1.0 - 1e-4 * lam) * norm2 or lam < 1e-3:
                break
            lam *= 0.5
        coef, r = trial, r_trial
    if np.max(np.abs(r)) < opts.tol:
        return coef
    raise HbmError(f"Newton did not converge at Omega = {omega:g} (max|R| = {np.max(np.abs(r)):.2e})",
                   omega)


def solve(params: SdofParams, omega: float, options: HbmOptions = HbmOptions(),
          guess: np.ndarray | None = None) -> HbmPoint:
    """The periodic solution at one frequency (from the settled response unless a guess is given)."""
    bal = Balance(params, options)
    return bal.point(newton(bal, omega, guess), omega)


def natural_continuation(params: SdofParams, omegas: np.ndarray,
                         options: HbmOptions = HbmOptions()) -> tuple[HbmPoint, ...]:
    """Newton at each W in turn from the previous solution; cannot pass a fold."""
    bal = Balance(params, options)
    coef, out = None, []
    for w in omegas:
        coef = newton(bal, float(w), coef)
        out.append(bal.point(coef, float(w)))
    return tuple(out)


def _tangent(jac: np.ndarray, d_omega: np.ndarray, prev: np.ndarray) -> np.ndarray:
    """Unit tangent of the branch, oriented along the previous one (Keller's bordered system)."""
    a = np.vstack([np.column_stack([jac, d_omega]), prev])
    rhs = np.zeros(a.shape[0])
    rhs[-1] = 1.0
    t = np.linalg.solve(a, rhs)
    return t / np.linalg.norm(t)


def continuation(params: SdofParams, omega_start: float, omega_end: float,
                 options: HbmOptions = HbmOptions(), max_points: int = 20000) -> Branch:
    """The branch from omega_start to omega_end by pseudo-arclength continuation in (Theta, W).

    Predictor y + ds t along the tangent; corrector Newton on [R(y) = 0, t . (y - y_pred) = 0];
    ds grows after easy corrections and halves after failures. Folds are where dW/ds changes sign.
    """
    if not (omega_start > 0 and omega_end > 0 and omega_start != omega_end):
        raise ValueError(f"frequencies {omega_start:g}, {omega_end:g}: must be > 0 and differ")
    bal = Balance(params, options)
    opts = options
    sense = 1.0 if omega_end > omega_start else -1.0
    y = np.append(newton(bal, omega_start), omega_start)
    _, jac, d_omega = bal.jacobian(y[:-1], y[-1])
    seed = np.zeros(bal.size + 1)
    seed[-1] = sense
    t = _tangent(jac, d_omega, seed)
    points, dw_ds = [bal.point(y[:-1], y[-1])], [t[-1]]
    ds = opts.ds
    while sense * (y[-1] - omega_end) < 0:
        if len(points) >= max_points:
            raise HbmError(f"continuation: {max_points} points without reaching {omega_end:g}",
                           float(y[-1]))
        corrected = _correct(bal, y + ds * t, t)
        if corrected is None:
            ds *= 0.5
            if ds < 1e-9:
                raise HbmError(f"continuation stalled at Omega = {y[-1]:g}", float(y[-1]))
            continue
        y, jac, d_omega, iters = corrected
        t = _tangent(jac, d_omega, t)
        points.append(bal.point(y[:-1], y[-1]))
        dw_ds.append(t[-1])
        ds = min(opts.ds_max, ds * 1.5) if iters <= 4 else ds
    return Branch(tuple(points), _folds(points, dw_ds))


def _correct(bal: Balance, pred: np.ndarray, t: np.ndarray, max_iter: int = 15) -> tuple | None:
    """Newton on [R(y) = 0, t . (y - pred) = 0] from the predictor: (y, J, dR/dW, iterations)
    at convergence, None when it fails."""
    z = pred.copy()
    for iters in range(1, max_iter + 1):
        r, jac, d_omega = bal.jacobian(z[:-1], z[-1])
        if np.max(np.abs(r)) < bal.options.tol:
            return z, jac, d_omega, iters
        aug = np.vstack([np.column_stack([jac, d_omega]), t])
        z = z + np.linalg.solve(aug, -np.append(r, t @ (z - pred)))
        if not np.all(np.isfinite(z)) or z[-1] <= 0:
            return None
    return None


def _folds(points: list[HbmPoint], dw: list[float]) -> tuple[Fold, ...]:
    out = []
    for i in range(1, len(points)):
        if dw[i - 1] * dw[i] < 0:  # turning point between i-1 and i: interpolate at dW/ds = 0
            s = dw[i - 1] / (dw[i - 1] - dw[i])
            a, b = points[i - 1], points[i]
            out.append(Fold(a.omega + s * (b.omega - a.omega), a.envelope + s * (b.envelope - a.envelope)))
    return tuple(out)


def on_sweep_path(params: SdofParams, branch: Branch, omegas: np.ndarray, direction: str,
                  options: HbmOptions = HbmOptions()) -> tuple[HbmPoint, ...]:
    """The solutions a slow sweep follows, at the given frequencies.

    A sweep stays on its branch until a fold and then jumps to the other branch at the same W.
    For a branch traced upwards in W, a run-up at W is therefore where the branch first reaches
    W (the running maximum of W along the arclength passes W), a run-down where it last does.
    The bracketing segment is interpolated and corrected by Newton at fixed W.
    """
    if direction not in ("up", "down"):
        raise ValueError(f"direction {direction!r}: must be 'up' or 'down'")
    bal = Balance(params, options)
    w = branch.omega
    coefs = np.array([q.coefficients for q in branch.points])
    if w[-1] < w[0]:  # traced downwards: reverse so that the rule below holds
        w, coefs = w[::-1], coefs[::-1]
    out = []
    for target in np.asarray(omegas, dtype=float):
        if not w.min() <= target <= w.max():
            raise ValueError(f"Omega = {target:g} outside the branch [{w.min():g}, {w.max():g}]")
        if direction == "up":
            k = max(int(np.argmax(w >= target)), 1)  # first point at or past target
        else:
            k = len(w) - 1 - int(np.argmax(w[::-1] <= target))  # last point at or below it
            k = min(k + 1, len(w) - 1)
        s = (target - w[k - 1]) / (w[k] - w[k - 1]) if w[k] != w[k - 1] else 1.0
        guess = coefs[k - 1] + s * (coefs[k] - coefs[k - 1])
        out.append(bal.point(newton(bal, float(target), guess), float(target)))
    return tuple(out)


def harmonic_balance(params: SdofParams, omegas: np.ndarray, options: HbmOptions = HbmOptions(),
                     direction: str = "up") -> HbmResult:
    """The ``hbm`` command: one W solved from the settled response, or a branch traced over the
    range of ``omegas`` and read off along the sweep path of ``direction``."""
    omegas = np.atleast_1d(np.asarray(omegas, dtype=float))
    if not (omegas.size and np.all(np.isfinite(omegas)) and np.all(omegas > 0)):
        raise ValueError(f"Omega {omegas.tolist()}: frequencies must be finite and > 0")
    if omegas.size == 1:
        return HbmResult(params, options, direction, (solve(params, float(omegas[0]), options),), ())
    lo, hi = float(omegas.min()), float(omegas.max())
    branch = continuation(params, lo, hi, options)
    points = on_sweep_path(params, branch, omegas, direction, options)
    return HbmResult(params, options, direction, points, branch.folds)
