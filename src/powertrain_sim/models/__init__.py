"""Equations of motion assembled from the elements.

Each model module offers the same interface, so that the stepper and the reference
integrator drive any of them: ``NSTATE``, ``NMODE``, ``NSWITCH``; compiled, with the mode of
the nonsmooth elements (elements/modes.py) and the flywheel speed omega0 and acceleration
a0: ``rhs(x, omega0, a0, mode, p, dx)``, ``switching(x, omega0, a0, mode, p, g)``,
``switching_rates(x, dx, a0, mode, p, gd)``, ``transition(x, omega0, a0, mode, p, j)``,
``write_frame(x, omega0, a0, mode, p, row)``, ``metric_state(x, p)``,
``mode_of(x, omega0, a0, p)``; and ``equilibrium(params, omega0)``, ``state_limits(params)``
and ``stable_step(params)`` in Python.
"""

from types import ModuleType

from . import fourdof, frame, sdof, twodof

MODELS: dict[str, ModuleType] = {"4dof": fourdof, "2dof": twodof}


def get_model(name: str) -> ModuleType:
    """The model module for '4dof' or '2dof'."""
    try:
        return MODELS[name]
    except KeyError:
        raise ValueError(f"unknown model '{name}', expected one of {sorted(MODELS)}") from None


__all__ = ["MODELS", "fourdof", "frame", "get_model", "sdof", "twodof"]
