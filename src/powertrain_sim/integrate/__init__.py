"""Time integration: the compiled real-time stepper and the exact solve_ivp reference.

The reference (scipy) is loaded on first use, so that the stepper's users (estimate, the
node) do not import scipy.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from .stepper import DEFAULT_H_MAX, Divergence, Stepper, StepResult

if TYPE_CHECKING:
    from .reference import Reference, exact_reference, reference_solution

__all__ = ["DEFAULT_H_MAX", "Divergence", "Reference", "StepResult", "Stepper", "exact_reference",
           "reference_solution"]

_REFERENCE = ("Reference", "exact_reference", "reference_solution")


def __getattr__(name: str) -> Any:
    if name in _REFERENCE:
        return getattr(importlib.import_module(".reference", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
