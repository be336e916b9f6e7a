"""Analyses built on the models: parameter identification (and, later, HBM and sweeps)."""

from .identify import IdentificationResult, ModalTargets, identify, load_targets

__all__ = ["IdentificationResult", "ModalTargets", "identify", "load_targets"]
