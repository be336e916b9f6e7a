"""Fitting parameters to a recording with a measured hub speed (docs/model.md, "Fitting")."""

from .features import WINDOW_S, HubFeatures, Recording, read_recording
from .solve import Combination, FitResult, check_free, fit

__all__ = ["WINDOW_S", "Combination", "FitResult", "HubFeatures", "Recording", "check_free",
           "fit", "read_recording"]
