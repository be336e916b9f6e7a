"""One module per physical element; each is a pure, compiled function of relative motion.

- ``modes``: the discontinuous laws exactly, by mode (the 4DOF and 2DOF models).
- ``smoothing``: the regularised step and sign (the SDOF study's damper law).
- ``damper``: the multi-staged clutch damper, Eq. (1).
- ``backlash``: the gear mesh with backlash, Eqs. (6)-(7).
"""

from .backlash import contact_loss, departure, mesh_force
from .damper import damper_stage, damper_torque, hysteresis_torque, spring_torque
from .smoothing import smooth_sign, smooth_step

__all__ = [
    "contact_loss",
    "damper_stage",
    "damper_torque",
    "departure",
    "hysteresis_torque",
    "mesh_force",
    "smooth_sign",
    "smooth_step",
    "spring_torque",
]
