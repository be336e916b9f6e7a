"""Time integration: the compiled real-time stepper and the solve_ivp reference."""

from .reference import reference_solution
from .stepper import DEFAULT_H_MAX, Divergence, Stepper, StepResult

__all__ = ["DEFAULT_H_MAX", "Divergence", "StepResult", "Stepper", "reference_solution"]
