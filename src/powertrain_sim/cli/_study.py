"""The study functions the commands call, by name: the one place that knows the modules of
``powertrain_sim.study``, so that moving one there is one line here. Imported on first use
(``_study.sweep(...)``), so a command loads only the study it runs."""

from __future__ import annotations

import importlib
from typing import Any

from ._common import LibDefault, default_of

WHERE: dict[str, str] = {
    # the vehicle: parameter studies of the 4DOF model (Figs. 6-7) and identification
    "sweep": "vehicle.sweep4dof", "compare": "vehicle.sweep4dof",
    "identify": "vehicle.identify", "load_targets": "vehicle.identify",
    "write_identified": "vehicle.identify",
    # the SDOF half of the paper
    "SLOW_ALPHA": "sdof.cases", "case": "sdof.cases",
    "run_sweep": "sdof.sweep", "OMEGA_LOW": "sdof.sweep", "OMEGA_HIGH": "sdof.sweep",
    "formulas_json": "sdof.formulas", "bridge": "sdof.bridge", "to_sdof": "sdof.bridge",
    "plot_envelopes": "sdof.sweep_plots", "plot_spectrograms": "sdof.sweep_plots",
    "reproduce": "sdof.reproduce", "STAGES": "sdof.reproduce",
    "HbmOptions": "sdof.hbm", "harmonic_balance": "sdof.hbm",
    "fig12": "sdof.hbm_plots", "compare_cases": "sdof.hbm_sweep",
}


def __getattr__(name: str) -> Any:
    if name not in WHERE:
        raise AttributeError(f"no study function {name!r} in cli._study.WHERE")
    return getattr(importlib.import_module(f"..study.{WHERE[name]}", __package__), name)


def default(name: str, param: str | None = None) -> LibDefault:
    """The default of ``param`` of study function ``name`` (or the constant ``name``)."""
    return LibDefault(lambda: __getattr__(name) if param is None
                      else default_of(__getattr__(name), param))
