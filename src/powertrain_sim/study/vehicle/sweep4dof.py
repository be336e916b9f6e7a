"""Parameter studies with the models over one input: Fig. 6 (a metric sweep of one parameter)
and Fig. 7 (the 4DOF against the reduced 2DOF model, Eq. 10).

Cases run in parallel (``pool.run_parallel``), one process per local core, each driving its own ``Estimator``
(the compiled kernel loads from the on-disk cache in every process).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ...estimator import Estimator
from ...models import frame as F
from ...params import DrivelineParams
from ...pool import run_parallel
from ...signals import FlywheelTrace, TransientMetrics, transient_metrics
from ...signals.inputs import RPM

Progress = Callable[[float, float], None]


def _run(job: tuple[DrivelineParams, str, np.ndarray, np.ndarray, tuple[float, float], bool]
         ) -> tuple[TransientMetrics, np.ndarray | None]:
    """One case (in a worker process): the window metrics, and the frames if ``keep``."""
    params, model, t, omega0, window, keep = job
    frames = Estimator(params, model=model).push(t, omega0).frames
    return transient_metrics(frames, params.b, window), (frames if keep else None)


def run_cases(cases: Sequence[tuple[DrivelineParams, str]], trace: FlywheelTrace,
              window: tuple[float, float], keep: bool = False,
              progress: Progress | None = None) -> list[tuple[TransientMetrics, np.ndarray | None]]:
    """(params, model) cases over one trace, in parallel; results in the cases' order."""
    jobs = [(p, m, trace.t, trace.omega0, window, keep) for p, m in cases]
    return run_parallel(_run, jobs, progress=progress)


@dataclass(frozen=True)
class SweepResult:
    """Metrics against a factor on one parameter (factor 1 = the base set)."""

    param: str
    base_value: float
    factors: tuple[float, ...]
    metrics: tuple[TransientMetrics, ...]
    window: tuple[float, float]
    input_name: str

    def column(self, name: str) -> np.ndarray:
        return np.array([getattr(m, name) for m in self.metrics])

    @property
    def correlation(self) -> float:
        """Pearson correlation of dtheta01_pp and rattle_23 over the cases (NaN if either is
        constant)."""
        a, b = self.column("theta01_dot_pp"), self.column("rattle_23")
        if np.ptp(a) == 0 or np.ptp(b) == 0:
            return float("nan")
        return float(np.corrcoef(a, b)[0, 1])

    def to_json(self) -> dict[str, Any]:
        corr = self.correlation
        return {"param": self.param, "base_value": self.base_value, "input": self.input_name,
                "window_s": list(self.window),
                "correlation_pp_rattle_23": None if np.isnan(corr) else corr,
                "cases": [{"factor": f, "value": f * self.base_value, **m.to_json()}
                          for f, m in zip(self.factors, self.metrics, strict=True)]}


def sweep(params: DrivelineParams, name: str, factors: Sequence[float], trace: FlywheelTrace,
          window: tuple[float, float], model: str = "4dof",
          progress: Progress | None = None) -> SweepResult:
    """Fig. 6: the metrics with ``name`` scaled by each factor. Every case's parameter set is
    validated before any runs (a factor that makes it invalid raises ParamError)."""
    base = float(getattr(params, name))
    cases = [(params.replace(**{name: f * base}), model) for f in factors]
    res = run_cases(cases, trace, window, progress=progress)
    return SweepResult(name, base, tuple(float(f) for f in factors), tuple(m for m, _ in res),
                       window, trace.name)


@dataclass(frozen=True)
class CompareResult:
    """4DOF against 2DOF on one input: window metrics, their differences, and the whole
    run's traces (both models give frames at the same output instants)."""

    metrics: dict[str, TransientMetrics]
    t: np.ndarray
    dtheta01: dict[str, np.ndarray]
    theta01: dict[str, np.ndarray]
    window: tuple[float, float]
    input_name: str

    def dtheta01_agreement(self, window: tuple[float, float] | None = None) -> tuple[float, float]:
        """(Pearson correlation, RMS difference in rpm) of the models' dtheta01 over a window
        (default: the metrics window)."""
        w = window or self.window
        sel = (self.t >= w[0]) & (self.t <= w[1])
        a, b = self.dtheta01["4dof"][sel], self.dtheta01["2dof"][sel]
        return float(np.corrcoef(a, b)[0, 1]), float(np.sqrt(np.mean((b - a) ** 2)) / RPM)

    def to_json(self) -> dict[str, Any]:
        a, b = self.metrics["4dof"].to_json(), self.metrics["2dof"].to_json()
        corr, rms = self.dtheta01_agreement()
        return {"input": self.input_name, "window_s": list(self.window),
                "4dof": a, "2dof": b,
                "difference_2dof_minus_4dof": {k: b[k] - a[k] for k in a if k != "n_samples"},
                "dtheta01_correlation": corr, "dtheta01_rms_difference_rpm": rms}


def compare(params: DrivelineParams, trace: FlywheelTrace, window: tuple[float, float],
            progress: Progress | None = None) -> CompareResult:
    """Fig. 7's point: the reduced model keeps the clutch response of the full one."""
    (m4, f4), (m2, f2) = run_cases([(params, "4dof"), (params, "2dof")], trace, window,
                                   keep=True, progress=progress)
    assert f4 is not None and f2 is not None  # keep=True: every case returns its frames
    if f4.shape != f2.shape or np.any(f4[:, F.T] != f2[:, F.T]):
        raise RuntimeError("the models' output instants differ")  # a model reset mid-run
    return CompareResult({"4dof": m4, "2dof": m2}, f4[:, F.T],
                         {"4dof": F.dtheta01(f4), "2dof": F.dtheta01(f2)},
                         {"4dof": f4[:, F.THETA01], "2dof": f2[:, F.THETA01]}, window, trace.name)
