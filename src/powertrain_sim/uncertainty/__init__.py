"""Monte Carlo over the estimated parameters and the input (docs/analysis.md, "uncertainty")."""

from .montecarlo import Bands, run_monte_carlo
from .spec import UncertaintySpec, load_spec

__all__ = ["Bands", "UncertaintySpec", "load_spec", "run_monte_carlo"]
