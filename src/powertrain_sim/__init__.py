"""powertrain_sim: a real-time nonlinear driveline estimator after Li & Singh (2015).

The physics core (``params``, ``elements``, ``models``, ``integrate``, ``signals``,
``study``, ``estimator``) imports numpy, scipy and numba only; ROS 2, bags and plots are
shells around it in their own subpackages.
"""

from importlib.metadata import PackageNotFoundError, version

from ._jitcache import configure as _configure_jit_cache

_configure_jit_cache()

try:
    __version__ = version("powertrain_sim")
except PackageNotFoundError:  # running from a source tree without installation
    __version__ = "0.0.0+unknown"

__all__ = ["__version__"]
