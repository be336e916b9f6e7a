"""State observer: the 4DOF model corrected by a measured hub speed (docs/model.md)."""

from .observer import Observer, ObserverConfig

__all__ = ["Observer", "ObserverConfig"]
