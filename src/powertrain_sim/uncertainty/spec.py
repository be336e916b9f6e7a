"""The ``uncertainty:`` section of a parameter YAML: which parameters are estimated, how well.

    uncertainty:
      parameters:          # relative one-sigma of each estimated parameter
        C01: 0.5
        Tp: 0.3
      input:               # of the synthetic inputs (signals/inputs.py)
        ripple: 0.25       # relative one-sigma of the ripple amplitudes, orders 2, 4, 6 together
        crank_speed: 0.1   # relative one-sigma of the cranking speed (start-up only)

Draws are log-normal about the file's value, p = p0 exp(sigma z), z standard normal: the
median is the file's value, the relative spread sigma for small sigma, and a positive value
stays positive (the parameters' own rules, params.py). No section: nothing is varied.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from ..params import _CHOICES, DEFAULT_CONFIG, DEPRECATED, FIELDS, ParamError, yaml_load

INPUT_KEYS: tuple[str, ...] = ("ripple", "crank_speed")


@dataclass(frozen=True)
class UncertaintySpec:
    parameters: dict[str, float] = field(default_factory=dict)
    input: dict[str, float] = field(default_factory=dict)


def _sigma(value: object, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value) \
            or value < 0:
        raise ParamError(f"{where}: a relative one-sigma must be a finite number >= 0, "
                         f"got {value!r}")
    return float(value)


def spec_from_mapping(data: object, source: str) -> UncertaintySpec:
    if data is None:
        return UncertaintySpec()
    if not isinstance(data, Mapping):
        raise ParamError(f"{source}: 'uncertainty' must be a mapping with 'parameters' and 'input'")
    unknown = set(data) - {"parameters", "input"}
    if unknown:
        raise ParamError(f"{source}: uncertainty: unknown key '{sorted(unknown)[0]}'")
    params, inp = data.get("parameters") or {}, data.get("input") or {}
    for name, sec in (("parameters", params), ("input", inp)):
        if not isinstance(sec, Mapping):
            raise ParamError(f"{source}: uncertainty.{name} must be a mapping")
    out_p: dict[str, float] = {}
    for k, v in params.items():
        if k not in FIELDS or k in _CHOICES or k in DEPRECATED:
            raise ParamError(f"{source}: uncertainty.parameters: unknown parameter '{k}'")
        out_p[k] = _sigma(v, f"{source}: uncertainty.parameters.{k}")
    out_i: dict[str, float] = {}
    for k, v in inp.items():
        if k not in INPUT_KEYS:
            raise ParamError(f"{source}: uncertainty.input: unknown key '{k}' "
                             f"(known: {', '.join(INPUT_KEYS)})")
        out_i[k] = _sigma(v, f"{source}: uncertainty.input.{k}")
    return UncertaintySpec(out_p, out_i)


def load_spec(path: str | Path | None = None) -> UncertaintySpec:
    """The ``uncertainty`` section of a parameter YAML (empty where there is none)."""
    path = Path(path) if path is not None else DEFAULT_CONFIG
    try:
        data = yaml_load(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise ParamError(f"{path}: cannot read ({exc.strerror})") from None
    except yaml.YAMLError as exc:
        raise ParamError(f"{path}: not valid YAML ({exc.__class__.__name__})") from None
    sec = data.get("uncertainty") if isinstance(data, Mapping) else None
    return spec_from_mapping(sec, str(path))
