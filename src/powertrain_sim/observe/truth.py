"""In-memory truth cases for the observer's tests and benchmark (until truth bags exist).

A case is a hidden parameter set (the config's with the uncertain parameters each 20 % off,
the sign drawn per parameter from the seed), simulated by the ``Estimator`` on the
start-up input; its hub speed omega1 at the input's stamps (1 kHz) plus white noise of
``hub_noise`` rad/s rms is the measurement. 0.7 rad/s rms is an assumed level for a
tooth-timing pickup at up to 1600 rpm (167 rad/s): a 60-tooth wheel timed at 1 us
quantises one tooth period's speed to omega^2 dt / (2 pi / 60) = 0.27 rad/s (computed), a
tooth-pitch error of 0.5 % (assumed) adds 0.8 rad/s; white, since the estimate resamples
per sample. The sensor model of issue 14 section 1 replaces it when it lands. The flywheel
speed is given to both models without noise, as in today's bags.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..estimator import Estimator
from ..models import frame as F
from ..params import DrivelineParams
from ..signals import FlywheelTrace, startup_trace

#: The parameters the truth hides 20 % off (issue 14 section 3): stage angles, K_II_c,
#: Tp, hysteresis, C01, drag.
HIDDEN: tuple[str, ...] = ("phi_I_c", "phi_I_d", "phi_II_c", "phi_II_d", "K_II_c", "Tp",
                           "H_I", "H_II_c", "H_II_d", "C01", "T_D1", "T_D2", "T_D3")
HUB_NOISE = 0.7  # rad/s rms


@dataclass(frozen=True)
class TruthCase:
    """A hidden parameter set, its simulated frames and the noisy hub speed."""

    seed: int
    params: DrivelineParams  # the hidden (true) parameters
    trace: FlywheelTrace  # the flywheel input
    frames: np.ndarray  # the true frames, one per input sample
    hub: np.ndarray  # measured hub speed (rad/s) at the input stamps


def truth_params(nominal: DrivelineParams, seed: int, off: float = 0.2) -> DrivelineParams:
    """The nominal set with each ``HIDDEN`` parameter scaled by 1 +- off (signs from seed)."""
    signs = np.random.default_rng(seed).choice([-1.0, 1.0], len(HIDDEN))
    return nominal.replace(**{n: getattr(nominal, n) * (1.0 + off * s)
                              for n, s in zip(HIDDEN, signs, strict=True)})


def truth_case(nominal: DrivelineParams, seed: int, duration_s: float = 2.0,
               hub_noise: float = HUB_NOISE, off: float = 0.2) -> TruthCase:
    """Simulate the hidden set of ``seed`` on the start-up input and measure its hub speed."""
    hidden = truth_params(nominal, seed, off)
    trace = startup_trace(duration_s=duration_s)
    frames = Estimator(hidden).push(trace.t, trace.omega0).frames
    noise = np.random.default_rng(seed + 1_000_003).standard_normal(trace.t.size)
    hub = frames[:, F.OMEGA1] + hub_noise * noise
    return TruthCase(seed, hidden, trace, frames, hub)
