"""Vehicle parameter set of the 4DOF driveline (Li & Singh 2015, Sec. 3), loaded from YAML.

Names follow the paper; every value is SI (REP-103): kg m^2, N m/rad, N/m, m, rad,
N m, N m s/rad, N s/m. The set is a frozen dataclass: it is validated once, on
construction, and can never be half-loaded or changed afterwards.
"""

from __future__ import annotations

import math
import re
import warnings
from collections.abc import Mapping
from dataclasses import MISSING, asdict, dataclass, field, fields
from pathlib import Path
from typing import TYPE_CHECKING, Any

import yaml

from .resources import config_path

if TYPE_CHECKING:  # numpy only where the kernels' array is made: `params` needs none
    import numpy as np

POSITIVE = "> 0"
NON_NEGATIVE = ">= 0"
CHOICE = "one of"
MESH_DAMPING: tuple[str, ...] = ("always", "contact")
#: Keys that still load, with a deprecation line, but no longer change the 4DOF/2DOF models.
DEPRECATED: dict[str, str] = {
    k: "the 4DOF and 2DOF models are integrated exactly (event-located stage, backlash and "
       "stick-slip switching, docs/model.md), without smoothing; this key now only sets the "
       "SDOF bridge's smoothing and can be removed"
    for k in ("eps_theta01", "eps_dtheta01")
}


def _p(unit: str, doc: str, rule: str = POSITIVE, default: float | None = None) -> Any:
    meta = {"unit": unit, "doc": doc, "rule": rule}
    if default is None:
        return field(metadata=meta)
    return field(default=default, metadata=meta)


class ParamError(ValueError):
    """A parameter file or mapping that cannot become a valid parameter set."""


@dataclass(frozen=True)
class DrivelineParams:
    """The 4DOF model's parameters, Eqs. (1)-(7). Sign convention: theta01 > 0 is drive side."""

    I1: float = _p("kg m^2", "clutch hub and disc inertia")
    I2: float = _p("kg m^2", "headset gear and input shaft inertia")
    I3: float = _p("kg m^2", "countershaft with its welded gears")
    I4: float = _p("kg m^2", "unloaded output gear inertia")
    K12: float = _p("N m/rad", "input shaft torsional stiffness, hub to headset gear")
    Kg: float = _p("N/m", "gear mesh stiffness along the line of action, K23 = K34")
    r_hi: float = _p("m", "base radius, headset gear on the input shaft")
    r_ho: float = _p("m", "base radius, headset gear on the countershaft")
    r_ui: float = _p("m", "base radius, countershaft gear of the unloaded pair")
    r_uo: float = _p("m", "base radius, unloaded output gear")
    b: float = _p("m", "gear backlash (total, +-b/2 about the centre)", NON_NEGATIVE)
    C01: float = _p("N m s/rad", "clutch damper viscous damping", NON_NEGATIVE)
    C12: float = _p("N m s/rad", "input shaft viscous damping", NON_NEGATIVE)
    C23: float = _p("N s/m", "headset mesh viscous damping", NON_NEGATIVE)
    C34: float = _p("N s/m", "unloaded mesh viscous damping", NON_NEGATIVE)
    K_I: float = _p("N m/rad", "stage I (pre-damper) stiffness", NON_NEGATIVE)
    K_II_c: float = _p("N m/rad", "stage II (main spring) stiffness, coast side")
    K_II_d: float = _p("N m/rad", "stage II (main spring) stiffness, drive side")
    K_III: float = _p("N m/rad", "stage III (stopper) stiffness, both sides")
    phi_I_c: float = _p("rad", "stage I travel, coast side")
    phi_I_d: float = _p("rad", "stage I travel, drive side")
    phi_II_c: float = _p("rad", "stage II travel, coast side")
    phi_II_d: float = _p("rad", "stage II travel, drive side")
    Tp: float = _p("N m", "preload torque jump at the stage I/II boundaries", NON_NEGATIVE)
    H_I: float = _p("N m", "hysteresis (total friction loop height) in stage I", NON_NEGATIVE)
    H_II_c: float = _p("N m", "hysteresis in stages II and III, coast side", NON_NEGATIVE)
    H_II_d: float = _p("N m", "hysteresis in stages II and III, drive side", NON_NEGATIVE)
    T_D1: float = _p("N m", "drag torque on the output gear I4", NON_NEGATIVE)
    T_D2: float = _p("N m", "drag torque on the countershaft I3", NON_NEGATIVE)
    T_D3: float = _p("N m", "drag torque on the input shaft I2", NON_NEGATIVE)
    mesh_damping: str = field(default="always", metadata={
        "unit": "", "rule": CHOICE, "choices": MESH_DAMPING,
        "doc": "where the mesh viscous damping acts: always (the paper's Eqs. 3-5, also "
               "across the open backlash) or contact (only on a flank, as Modelica's "
               "ElastoBacklash)"})
    eps_theta01: float = _p(
        "rad", "deprecated: the 4DOF/2DOF models are exact; smoothing scale of the preload "
        "step for the SDOF bridge only (study/bridge.py)", NON_NEGATIVE, 1e-3
    )
    eps_dtheta01: float = _p(
        "rad/s", "deprecated: the 4DOF/2DOF models are exact; smoothing scale of the "
        "friction sign for the SDOF bridge only (study/bridge.py)", NON_NEGATIVE, 0.05
    )

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if f.metadata["rule"] == CHOICE:
                if value not in f.metadata["choices"]:
                    choices = " | ".join(f.metadata["choices"])
                    raise ParamError(f"key '{f.name}': must be {choices}, got {value!r}")
                continue
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise ParamError(f"key '{f.name}': expected a number, got {value!r}")
            if not math.isfinite(value):
                raise ParamError(f"key '{f.name}': must be finite, got {value!r}")
            rule = f.metadata["rule"]
            if (rule == POSITIVE and value <= 0) or (rule == NON_NEGATIVE and value < 0):
                unit = f.metadata["unit"]
                raise ParamError(f"key '{f.name}': must be {rule} {unit}, got {value!r}")
            object.__setattr__(self, f.name, float(value))

    # --- conversions -------------------------------------------------------------
    def to_dict(self) -> dict[str, float]:
        """Flat mapping, paper names, SI units."""
        return asdict(self)

    def as_array(self) -> np.ndarray:
        """Packed for the compiled kernels, in the order of ``FIELDS``."""
        import numpy as np

        return np.array([_numeric(self, n) for n in FIELDS], dtype=np.float64)

    def replace(self, **changes: float | str) -> DrivelineParams:
        """A validated copy with some values changed."""
        unknown = set(changes) - set(FIELDS)
        if unknown:
            raise ParamError(f"unknown key '{sorted(unknown)[0]}'")
        values: dict[str, Any] = {**self.to_dict(), **changes}
        return DrivelineParams(**values)

    # --- derived quantities ---------------------------------------------------------
    @property
    def ratio_head(self) -> float:
        """|dtheta3/dtheta2| with the headset pair in contact: r_hi / r_ho."""
        return self.r_hi / self.r_ho

    @property
    def ratio_out(self) -> float:
        """|dtheta4/dtheta2| with both pairs in contact: r_hi r_ui / (r_ho r_uo)."""
        return self.r_hi * self.r_ui / (self.r_ho * self.r_uo)

    @property
    def I_reduced(self) -> float:
        """Eq. (10): hub and gears lumped, inertias reflected to the input shaft (kg m^2)."""
        return self.I1 + self.I2 + self.I3 * self.ratio_head**2 + self.I4 * self.ratio_out**2

    @property
    def T_D_reduced(self) -> float:
        """Eq. (10): drag torques reflected to the input shaft by equal power (N m)."""
        return self.T_D3 + self.T_D2 * self.ratio_head + self.T_D1 * self.ratio_out


def _numeric(p: DrivelineParams, name: str) -> float:
    """A field as the compiled kernels see it: a choice as its index in the choices."""
    value = getattr(p, name)
    if isinstance(value, str):
        return float(_CHOICES[name].index(value))
    return value


FIELDS: tuple[str, ...] = tuple(f.name for f in fields(DrivelineParams))
_CHOICES: dict[str, tuple[str, ...]] = {
    f.name: f.metadata["choices"] for f in fields(DrivelineParams) if "choices" in f.metadata}
REQUIRED: tuple[str, ...] = tuple(f.name for f in fields(DrivelineParams) if f.default is MISSING)
UNITS: dict[str, str] = {f.name: f.metadata["unit"] for f in fields(DrivelineParams)}
DOCS: dict[str, str] = {f.name: f.metadata["doc"] for f in fields(DrivelineParams)}

class _SafeLoader(getattr(yaml, "CSafeLoader", yaml.SafeLoader)):  # type: ignore[misc]
    """The safe loader (libyaml's where PyYAML has it: a config in ~2 ms, not ~20), reading
    floats as YAML 1.2 does: '3.2e4' is a number, not a string."""


_SafeLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"""^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
                  |[-+]?(?:[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)
                  |\.[0-9_]+(?:[eE][-+]?[0-9]+)?
                  |[-+]?\.(?:inf|Inf|INF)
                  |\.(?:nan|NaN|NAN))$""", re.X),
    list("-+0123456789."),
)


def yaml_load(text: str) -> Any:
    """Parse YAML text with the safe loader (numbers in exponent form included)."""
    return yaml.load(text, Loader=_SafeLoader)


#: Top-level sections of a parameter file that are not parameters: ``uncertainty`` (the
#: estimated parameters' relative one-sigma, read by ``uncertainty/spec.py``).
SECTIONS: tuple[str, ...] = ("uncertainty",)

DEFAULT_CONFIG = config_path("truck_4dof.yaml")  # package data: there in an installed copy too


def params_from_mapping(data: Any, source: str = "parameters") -> DrivelineParams:
    """Validate a plain mapping (as parsed from YAML or JSON) into a parameter set."""
    if not isinstance(data, Mapping):
        raise ParamError(f"{source}: expected a mapping of parameter names to numbers")
    unknown = [k for k in data if k not in FIELDS]
    if unknown:
        raise ParamError(f"{source}: unknown key '{unknown[0]}'")
    missing = [k for k in REQUIRED if k not in data]
    if missing:
        raise ParamError(f"{source}: missing key '{missing[0]}'")
    try:
        return DrivelineParams(**dict(data))
    except ParamError as exc:
        raise ParamError(f"{source}: {exc}") from None


def load_params(path: str | Path | None = None) -> DrivelineParams:
    """Read a YAML parameter file with the safe loader and validate it whole."""
    path = Path(path) if path is not None else DEFAULT_CONFIG
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ParamError(f"{path}: cannot read ({exc.strerror})") from None
    try:
        data = yaml_load(text)
    except yaml.YAMLError as exc:
        raise ParamError(f"{path}: not valid YAML ({exc.__class__.__name__})") from None
    if isinstance(data, Mapping):  # sections that are not parameters (docs/model.md)
        data = {k: v for k, v in data.items() if k not in SECTIONS}
    params = params_from_mapping(data, str(path))
    if isinstance(data, Mapping):
        for key in DEPRECATED.keys() & data.keys():
            warnings.warn(f"{path}: key '{key}' is deprecated: {DEPRECATED[key]}",
                          FutureWarning, stacklevel=2)
    return params


#: Index of each parameter in ``DrivelineParams.as_array()`` (for the compiled kernels).
INDEX: dict[str, int] = {name: i for i, name in enumerate(FIELDS)}


def yaml_with_values(base_path: str | Path, values: Mapping[str, float],
                     comment: Any = None) -> str:
    """The text of the YAML at ``base_path`` with ``values`` put in (6 significant digits),
    every other line as it was (ruamel.yaml's round trip). ``comment(name, old)``, if
    given, is the new end-of-line comment of each changed key, from its old one (``old``:
    the text after "# ", or ""). ruamel keeps a key's comment token together with the
    full-line comments that follow it (the next group's heading): only its first line is
    replaced."""
    import io

    from ruamel.yaml import YAML
    from ruamel.yaml.tokens import CommentToken

    y = YAML()  # round-trip mode
    y.preserve_quotes = True
    y.width = 4096  # a comment stays on one line
    doc = y.load(Path(base_path).read_text(encoding="utf-8"))
    for name, value in values.items():
        doc[name] = float(f"{value:.6g}")
        if comment is None:
            continue
        tokens = doc.ca.items.get(name)
        token = tokens[2] if tokens and len(tokens) > 2 else None
        if isinstance(token, CommentToken):
            first, nl, rest = token.value.partition("\n")
            token.value = comment(name, first.lstrip("#").strip()) + nl + rest
        else:
            doc.yaml_add_eol_comment(comment(name, ""), name, column=20)
    stream = io.StringIO()
    y.dump(doc, stream)
    return stream.getvalue()
