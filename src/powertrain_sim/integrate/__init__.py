"""Time integration: the compiled real-time stepper and the exact solve_ivp reference."""

from .reference import Reference, exact_reference, reference_solution
from .stepper import DEFAULT_H_MAX, Divergence, Stepper, StepResult

__all__ = ["DEFAULT_H_MAX", "Divergence", "Reference", "StepResult", "Stepper", "exact_reference",
           "reference_solution"]
