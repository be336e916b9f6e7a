"""Identify the linear parameters of the 4DOF model from measured natural frequencies.

The paper gives Table 1 (eigen-solutions of the linearised model: b = 0, one clutch stage
active, flywheel fixed) but no parameter values. This fits the chosen free parameters so
that ``models.fourdof.modes`` reproduces target frequencies (and, optionally, eigenvector
magnitudes), by weighted nonlinear least squares in log-parameters within bounds:

    r = [ (f_i / f_i* - 1) / sf ,  (|v_ij| - |v_ij*|) / sv ,  ln(p_k / p_k0) / sp ]

The last group is a weak prior pulling every free parameter towards its starting value,
which fixes what the targets cannot (e.g. only Kg r^2 is seen by the frequencies, not Kg
and r apart) and keeps the result near plausible engineering values. Several starts
(the base point and seeded random points in the bounds) guard against local minima.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from scipy.optimize import least_squares

from ... import interrupt
from ...fsutil import atomic_write_text
from ...models.fourdof import STAGES, modes
from ...params import FIELDS, DrivelineParams, ParamError, yaml_load, yaml_with_values

#: Default plausibility box (SI) for a light/medium-duty manual driveline.
DEFAULT_BOUNDS: dict[str, tuple[float, float]] = {
    "I1": (1e-3, 3e-2),  # clutch hub with disc, kg m^2
    "I2": (5e-4, 2e-2),  # input shaft with headset gear
    "I3": (1e-3, 3e-2),  # countershaft with its gears
    "I4": (1e-4, 1e-2),  # one idling output gear
    "K12": (5e3, 5e5),  # N m/rad, input shaft
    "Kg": (5e7, 1e9),  # N/m, spur/helical mesh stiffness
    "r_hi": (0.015, 0.08),
    "r_ho": (0.015, 0.08),
    "r_ui": (0.015, 0.08),
    "r_uo": (0.015, 0.08),
    "K_I": (5.0, 1e3),  # N m/rad, pre-damper (0.1 - 17 N m/deg)
    "K_II_d": (100.0, 2e4),  # N m/rad, main springs
    "K_II_c": (100.0, 2e4),
}


@dataclass(frozen=True)
class ModalTargets:
    """Target frequencies (Hz) and optional eigenvector magnitudes (5 entries) per stage."""

    frequencies_hz: Mapping[str, tuple[float, ...]]
    shapes: Mapping[str, tuple[tuple[float, ...], ...]]
    free: tuple[str, ...]
    bounds: Mapping[str, tuple[float, float]]


    def with_free(self, free: tuple[str, ...]) -> ModalTargets:
        missing = [k for k in free if k not in self.bounds]
        if missing:
            raise ParamError(f"no bounds for free parameter '{missing[0]}'")
        return ModalTargets(self.frequencies_hz, self.shapes, free, self.bounds)


@dataclass(frozen=True)
class IdentificationResult:
    params: DrivelineParams
    frequency_error: dict[str, list[float]]  # relative, per stage and mode
    shape_error: dict[str, list[float]]  # max |magnitude difference| per mode
    max_frequency_error: float
    max_shape_error: float
    cost: float

    def to_json(self) -> dict[str, Any]:
        return {
            "max_frequency_error": self.max_frequency_error,
            "max_shape_error": self.max_shape_error,
            "frequency_error": self.frequency_error,
            "shape_error": self.shape_error,
            "cost": self.cost,
            "identified": {k: getattr(self.params, k) for k in self.free},
        }

    free: tuple[str, ...] = ()


def load_targets(path: str | Path) -> ModalTargets:
    """Read a targets YAML: ``stages: {I: {frequencies_hz: [...], shapes: [[...]]}, ...}``,
    ``free: [names]`` and optional ``bounds: {name: [lo, hi]}``."""
    path = Path(path)
    try:
        data = yaml_load(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise ParamError(f"{path}: cannot read ({exc.strerror})") from None
    if not isinstance(data, Mapping) or not isinstance(data.get("stages"), Mapping):
        raise ParamError(f"{path}: expected a mapping with 'stages'")
    freqs: dict[str, tuple[float, ...]] = {}
    shapes: dict[str, tuple[tuple[float, ...], ...]] = {}
    for stage, spec in data["stages"].items():
        if stage not in STAGES:
            raise ParamError(f"{path}: unknown stage '{stage}', expected one of {STAGES}")
        f = _numbers(spec.get("frequencies_hz") if isinstance(spec, Mapping) else None)
        if f is None or not 1 <= len(f) <= 4 or min(f) <= 0:
            raise ParamError(f"{path}: stages.{stage}.frequencies_hz: 1 to 4 positive numbers")
        freqs[stage] = f
        if spec.get("shapes") is not None:
            rows = [_numbers(r) for r in spec["shapes"]]
            if len(rows) != len(f) or any(r is None or len(r) != 5 for r in rows):
                raise ParamError(f"{path}: stages.{stage}.shapes: one 5-entry row per frequency")
            shapes[stage] = tuple(rows)  # type: ignore[arg-type]
    free = tuple(data.get("free") or ())
    bad = [k for k in free if k not in FIELDS]
    if not free or bad:
        hint = f" ('{bad[0]}'?)" if bad else ""
        raise ParamError(f"{path}: free: a list of parameter names{hint}")
    bounds = dict(DEFAULT_BOUNDS)
    for k, v in (data.get("bounds") or {}).items():
        lohi = _numbers(v)
        if k not in FIELDS or lohi is None or len(lohi) != 2 or not 0 < lohi[0] < lohi[1]:
            raise ParamError(f"{path}: bounds.{k}: expected [lo, hi] with 0 < lo < hi")
        bounds[k] = (lohi[0], lohi[1])
    missing = [k for k in free if k not in bounds]
    if missing:
        raise ParamError(f"{path}: no bounds for free parameter '{missing[0]}'")
    return ModalTargets(freqs, shapes, free, bounds)


def _numbers(seq: Any) -> tuple[float, ...] | None:
    if not isinstance(seq, Sequence) or isinstance(seq, str):
        return None
    if not all(isinstance(v, int | float) and not isinstance(v, bool) for v in seq):
        return None
    return tuple(float(v) for v in seq)


def _errors(p: DrivelineParams, targets: ModalTargets) -> tuple[dict, dict]:
    fe: dict[str, list[float]] = {}
    se: dict[str, list[float]] = {}
    for stage, f_t in targets.frequencies_hz.items():
        m = modes(p, stage)
        fe[stage] = [m.frequencies_hz[i] / f - 1.0 for i, f in enumerate(f_t)]
        if stage in targets.shapes:
            se[stage] = [
                float(np.max(np.abs(np.array(m.shapes[i]) - np.array(v))))
                for i, v in enumerate(targets.shapes[stage])
            ]
    return fe, se


def identify(
    base: DrivelineParams,
    targets: ModalTargets,
    starts: int = 8,
    seed: int = 0,
    freq_scale: float = 2e-3,
    shape_scale: float = 0.02,
    prior_scale: float = 2.0,
    progress: Callable[[float, float], None] | None = None,
) -> IdentificationResult:
    """Fit ``targets.free`` of ``base`` (see module doc); deterministic for a given seed.
    ``progress(done, starts)`` after each start; a signal (``interrupt``) stops between them."""
    names = targets.free
    lo = np.log([targets.bounds[k][0] for k in names])
    hi = np.log([targets.bounds[k][1] for k in names])
    z0 = np.log([getattr(base, k) for k in names])
    if np.any(z0 < lo) or np.any(z0 > hi):
        k = names[int(np.argmax((z0 < lo) | (z0 > hi)))]
        raise ParamError(f"base value of '{k}' lies outside its bounds {targets.bounds[k]}")

    def residual(z: np.ndarray) -> np.ndarray:
        p = base.replace(**dict(zip(names, np.exp(z), strict=True)))
        out: list[float] = []
        for stage, f_t in targets.frequencies_hz.items():
            m = modes(p, stage)
            out += [(m.frequencies_hz[i] / f - 1.0) / freq_scale for i, f in enumerate(f_t)]
            for i, v in enumerate(targets.shapes.get(stage, ())):
                out += list((np.array(m.shapes[i][1:]) - np.array(v[1:])) / shape_scale)
        out += list((z - z0) / prior_scale)
        return np.array(out)

    rng = np.random.default_rng(seed)
    best = None
    for s in range(starts):
        start = z0 if s == 0 else rng.uniform(lo, hi)
        sol = least_squares(residual, start, bounds=(lo, hi), x_scale=1.0, xtol=1e-12,
                            ftol=1e-12, max_nfev=4000)
        if best is None or sol.cost < best.cost:
            best = sol
        if progress is not None:
            progress(s + 1, starts)
        interrupt.check()
    assert best is not None
    p = base.replace(**dict(zip(names, np.exp(best.x), strict=True)))
    fe, se = _errors(p, targets)
    return IdentificationResult(
        params=p,
        frequency_error=fe,
        shape_error=se,
        max_frequency_error=max(abs(e) for v in fe.values() for e in v),
        max_shape_error=max((e for v in se.values() for e in v), default=0.0),
        cost=float(best.cost),
        free=names,
    )


def write_identified(base_path: str | Path, result: IdentificationResult, out: str | Path) -> None:
    """Write the base YAML with the identified values replaced, comments kept (atomic)."""
    values = {k: getattr(result.params, k) for k in result.free}
    atomic_write_text(Path(out), yaml_with_values(base_path, values))
