"""FITTED.yaml: the base YAML with the fitted values, each with a comment saying where from.

Every other line of the base file stays as it was (``params.yaml_with_values``); each
fitted key's comment becomes "# fitted from BAG: sigma S UNIT (was V; <the base comment>)".
"""

from __future__ import annotations

from pathlib import Path

from ..fsutil import atomic_write_text
from ..params import UNITS, yaml_with_values
from .solve import FitResult


def _comment(result: FitResult, name: str, bag: str, old: str) -> str:
    sd = result.std.get(name, float("nan"))
    was = f"was {getattr(result.base, name):.6g}"
    cond = ""
    if name in result.conditional:
        held = [h for c in result.combinations if name in c.parameters for h in c.held]
        cond = f", given {', '.join(held)} held (not identifiable)"
    text = f"fitted from {bag}: sigma {sd:.3g} {UNITS[name]}{cond} ({was}"
    return f"# {text}{'; ' + old if old else ''})"


def fitted_yaml(base_path: str | Path, result: FitResult, bag: str) -> str:
    """The text of FITTED.yaml (see module doc)."""
    return yaml_with_values(base_path, result.fitted,
                            lambda name, old: _comment(result, name, bag, old))


def write_fitted(base_path: str | Path, result: FitResult, bag: str, out: str | Path) -> None:
    atomic_write_text(Path(out), fitted_yaml(base_path, result, bag))
