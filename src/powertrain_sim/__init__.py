"""powertrain_sim: a real-time nonlinear driveline estimator after Li & Singh (2015).

The physics core (``params``, ``elements``, ``models``, ``integrate``, ``signals``,
``study``, ``estimator``) imports numpy, scipy and numba only; ROS 2, bags and plots are
shells around it in their own subpackages.
"""

from __future__ import annotations

from typing import Any

from ._jitcache import configure as _configure_jit_cache

_configure_jit_cache()

__all__ = ["__version__"]


def _installed_version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("powertrain_sim")
    except PackageNotFoundError:  # running from a source tree without installation
        return "0.0.0+unknown"


def __getattr__(name: str) -> Any:
    # ``__version__`` on first use: importlib.metadata costs ~30 ms that --help need not pay
    if name == "__version__":
        value = globals()["__version__"] = _installed_version()
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
