"""Truth cases for the fit: a hidden parameter set, its hub speed measured with noise.

As ``observe/truth.py`` (the observer's), on the synthetic start-up: the hidden set is the
nominal one with each of ``names`` 20 % off (the sign per parameter drawn from the seed),
simulated by the ``Estimator``; the measurement is its hub speed omega1 at the input's
stamps (1 kHz) plus white noise of ``hub_noise`` rad/s rms (0.7: ``observe.truth``'s
assumed tooth-timing pickup). ``span_s``: the recording's length.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..estimator import Estimator
from ..models import frame as F
from ..observe.truth import HUB_NOISE
from ..params import DrivelineParams
from ..signals import startup_trace
from .features import Recording


@dataclass(frozen=True)
class FitCase:
    seed: int
    truth: DrivelineParams
    recording: Recording


def fit_case(nominal: DrivelineParams, names: Sequence[str], seed: int, span_s: float = 0.35,
             off: float = 0.2, hub_noise: float = HUB_NOISE) -> FitCase:
    signs = np.random.default_rng(seed).choice([-1.0, 1.0], len(names))
    truth = nominal.replace(**{n: getattr(nominal, n) * (1.0 + off * s)
                               for n, s in zip(names, signs, strict=True)})
    tr = startup_trace(duration_s=span_s)
    frames = Estimator(truth).push(tr.t, tr.omega0).frames
    noise = np.random.default_rng(seed + 1_000_003).standard_normal(tr.t.size)
    hub = frames[:, F.OMEGA1] + hub_noise * noise
    ns = np.rint(tr.t * 1e9).astype(np.int64)
    return FitCase(seed, truth, Recording(ns, tr.omega0, hub, f"truth case {seed}"))
