"""The study functions the commands call, by name: the one place that knows the modules of
``powertrain_sim.study``, so that moving one there is one line here. Imported on first use
(``_study.sweep(...)``), so a command loads only the study it runs."""

from __future__ import annotations

import importlib
from typing import Any

from ._common import LibDefault, default_of

WHERE: dict[str, str] = {
    # the vehicle: parameter studies of the 4DOF model (Figs. 6-7) and identification
    "sweep": "sweep4dof", "compare": "sweep4dof",
    "identify": "identify", "load_targets": "identify", "write_identified": "identify",
    # the SDOF half of the paper
    "SLOW_ALPHA": "cases", "case": "cases",
    "run_sweep": "sweep", "OMEGA_LOW": "sweep", "OMEGA_HIGH": "sweep",
    "formulas_json": "formulas", "bridge": "bridge", "to_sdof": "bridge",
    "plot_envelopes": "sweep_plots", "plot_spectrograms": "sweep_plots",
    "reproduce": "reproduce",
    "HbmOptions": "hbm", "harmonic_balance": "hbm",
    "fig12": "hbm_plots", "compare_cases": "hbm_sweep",
}


def __getattr__(name: str) -> Any:
    if name not in WHERE:
        raise AttributeError(f"no study function {name!r} in cli._study.WHERE")
    return getattr(importlib.import_module(f"..study.{WHERE[name]}", __package__), name)


def default(name: str, param: str | None = None) -> LibDefault:
    """The default of ``param`` of study function ``name`` (or the constant ``name``)."""
    return LibDefault(lambda: __getattr__(name) if param is None
                      else default_of(__getattr__(name), param))
