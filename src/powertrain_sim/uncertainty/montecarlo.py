"""Monte Carlo of the start-up metrics over the estimated parameters and the input.

Every sample draws each estimated parameter (``spec.parameters``) and, for the synthetic
inputs, the ripple amplitude and the cranking speed (``spec.input``) log-normally about the
config's and the input's values (``spec.py``); the draws are made in the parent from
``numpy.random.default_rng(seed)`` in a fixed order before any case runs, so a seed gives
the same bands for any number of workers. Each case runs the ``Estimator`` on its input
(``pool.run_parallel``), and returns the Table 2 quantities and rattle metrics over the
window (``signals.transient_metrics``) and the peak-hold envelope of dtheta01 (the
report's, ``signals.envelope``: hold one period of the base set's 12 Hz clutch mode) on
a grid of ``GRID_S``. Bands: the 5, 50 and 95 % percentiles over the samples (numpy's
linear interpolation), of every metric and of the envelope at every grid time.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from ..estimator import Estimator
from ..models import frame as F
from ..models.fourdof import modes
from ..params import DrivelineParams
from ..pool import run_parallel
from ..signals import FlywheelTrace, shutdown_trace, startup_trace, transient_metrics
from ..signals.envelope import peak_hold_envelope
from ..signals.inputs import RPM, Pulsation
from .spec import UncertaintySpec

GRID_S = 0.005  # s, the envelope band's time grid
PERCENTILES = (5.0, 50.0, 95.0)
METRICS = ("theta01_dot_max_rpm", "theta01_dot_min_rpm", "theta01_dot_pp_rpm", "t_max_s",
           "rattle_23_pct", "rattle_34_pct", "loss_fraction_23", "loss_fraction_34")


@dataclass(frozen=True)
class Case:
    """One sample: the parameter set, the input's factors, what is needed to rebuild it."""

    params: DrivelineParams
    input_name: str  # startup | shutdown | other (a given trace)
    trace_kw: dict[str, float]
    ripple: float
    crank: float
    window: tuple[float, float]
    hold_s: float
    grid: np.ndarray
    given: FlywheelTrace | None = None


@dataclass
class Bands:
    samples: int
    seed: int
    varied: list[str]
    sigma: dict[str, float]
    input_varied: bool
    window: tuple[float, float]
    metrics: dict[str, np.ndarray]  # per sample
    grid: np.ndarray
    envelope: np.ndarray  # (samples, grid) rpm
    hold_s: float

    def band(self, values: np.ndarray) -> dict[str, float]:
        p = np.percentile(values, PERCENTILES)
        return {"p05": float(p[0]), "p50": float(p[1]), "p95": float(p[2])}

    def envelope_band(self) -> np.ndarray:
        """(3, grid): the 5, 50, 95 % envelope (rpm) at every grid time."""
        return np.percentile(self.envelope, PERCENTILES, axis=0)

    def to_json(self) -> dict[str, Any]:
        env = self.envelope_band()
        return {"samples": self.samples, "seed": self.seed, "varied": self.varied,
                "sigma_relative": self.sigma, "input_varied": self.input_varied,
                "window_s": list(self.window),
                "bands": {k: self.band(v) for k, v in self.metrics.items()},
                "envelope": {"t_s": self.grid.tolist(), "hold_s": self.hold_s,
                             "dtheta01_rpm": {"p05": env[0].tolist(), "p50": env[1].tolist(),
                                              "p95": env[2].tolist()}}}


def _trace(case: Case) -> FlywheelTrace:
    if case.given is not None:
        return case.given
    base = Pulsation()
    pul = replace(base, a2_rpm=base.a2_rpm * case.ripple, a4_rpm=base.a4_rpm * case.ripple,
                  a6_rpm=base.a6_rpm * case.ripple)
    if case.input_name == "startup":
        crank = float(inspect.signature(startup_trace).parameters["crank_rpm"].default)
        return startup_trace(**case.trace_kw, crank_rpm=crank * case.crank, pulsation=pul)
    return shutdown_trace(**case.trace_kw, pulsation=pul)


def run_case(case: Case) -> tuple[dict[str, float], np.ndarray]:
    """The metrics over the window and the dtheta01 envelope (rpm) on the grid."""
    tr = _trace(case)
    block = Estimator(case.params).push(tr.t, tr.omega0)
    m = transient_metrics(block.frames, case.params.b, case.window, block.sub).to_json()
    fr = block.frames
    t = fr[:, F.T]
    sel = (t >= case.window[0]) & (t <= case.window[1])
    env = peak_hold_envelope(t[sel], F.dtheta01(fr[sel]), case.hold_s)
    return ({k: float(m[k]) for k in METRICS},
            np.interp(case.grid, env.t, env.envelope) / RPM)


def run_monte_carlo(params: DrivelineParams, spec: UncertaintySpec, input_name: str,
                    trace: FlywheelTrace, window: tuple[float, float], samples: int,
                    seed: int = 0, workers: int | None = None,
                    progress: Callable[[float, float], None] | None = None) -> Bands:
    """``samples`` cases (see the module doc); ``trace`` is the input as given, rebuilt
    with the drawn ripple and cranking speed where it is a synthetic one."""
    if samples < 1:
        raise ValueError(f"samples {samples}: must be >= 1")
    synthetic = input_name in ("startup", "shutdown")
    names = sorted(spec.parameters)
    inputs = [k for k in ("ripple", "crank_speed") if synthetic and
              not (k == "crank_speed" and input_name != "startup")]
    rng = np.random.default_rng(seed)
    z = rng.standard_normal((samples, len(names) + 2))  # fixed order: parameters, ripple, crank
    sig_p = np.array([spec.parameters[n] for n in names])
    fac_p = np.exp(z[:, :len(names)] * sig_p)
    ripple = np.exp(z[:, -2] * (spec.input.get("ripple", 0.0) if "ripple" in inputs else 0.0))
    crank = np.exp(z[:, -1] * (spec.input.get("crank_speed", 0.0)
                               if "crank_speed" in inputs else 0.0))
    end = min(float(trace.t[-1]), window[1])
    kw = {"rate_hz": trace.rate_hz, "duration_s": end} if synthetic else {}
    hold = 1.0 / min(modes(params, "I").frequencies_hz)
    grid = np.arange(window[0], end + 1e-12, GRID_S)
    cases = []
    for i in range(samples):
        p = params.replace(**{n: getattr(params, n) * float(fac_p[i, j])
                              for j, n in enumerate(names)}) if names else params
        cases.append(Case(p, input_name if synthetic else "given", kw, float(ripple[i]),
                          float(crank[i]), window, hold, grid, None if synthetic else trace))
    out = run_parallel(run_case, cases, workers=workers, chunksize=max(1, samples // 32),
                       progress=progress)
    metrics = {k: np.array([o[0][k] for o in out]) for k in METRICS}
    varied = [n for n in names if spec.parameters[n] > 0]
    varied += [f"input.{k}" for k in inputs if spec.input.get(k, 0.0) > 0]
    sigma = {n: spec.parameters[n] for n in names}
    sigma.update({f"input.{k}": spec.input.get(k, 0.0) for k in inputs})
    return Bands(samples, seed, varied, sigma, synthetic, window, metrics, grid,
                 np.array([o[1] for o in out]), hold)
