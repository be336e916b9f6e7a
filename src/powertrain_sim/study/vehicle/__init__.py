"""The vehicle (4DOF) studies: parameter identification and parameter sweeps."""

from .identify import IdentificationResult, ModalTargets, identify, load_targets

__all__ = ["IdentificationResult", "ModalTargets", "identify", "load_targets"]
