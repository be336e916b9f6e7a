"""FITTED.yaml: the base YAML with the fitted values, each with a comment saying where from.

ruamel.yaml's round-trip mode keeps every other line of the base file as it was. A key's
end-of-line comment token also holds the full-line comments that follow it (the next
group's heading), so only the token's first line is replaced: "# fitted from BAG:
sigma S UNIT (was V; <the base comment>)".
"""

from __future__ import annotations

import io
from pathlib import Path

from ruamel.yaml import YAML
from ruamel.yaml.tokens import CommentToken

from ..fsutil import atomic_write_text
from ..params import UNITS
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
    yaml = YAML()
    yaml.preserve_quotes = True
    yaml.width = 4096  # one comment one line
    doc = yaml.load(Path(base_path).read_text(encoding="utf-8"))
    for name, value in result.fitted.items():
        doc[name] = float(f"{value:.6g}")
        tokens = doc.ca.items.get(name)
        token = tokens[2] if tokens and len(tokens) > 2 else None
        if isinstance(token, CommentToken):
            first, nl, rest = token.value.partition("\n")
            old = first.lstrip("#").strip()
            token.value = _comment(result, name, bag, old) + nl + rest
        else:
            doc.yaml_add_eol_comment(_comment(result, name, bag, ""), name, column=20)
    stream = io.StringIO()
    yaml.dump(doc, stream)
    return stream.getvalue()


def write_fitted(base_path: str | Path, result: FitResult, bag: str, out: str | Path) -> None:
    atomic_write_text(Path(out), fitted_yaml(base_path, result, bag))
