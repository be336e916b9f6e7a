"""The fit's residual through the speed sensors: the model seen as the vehicle's pickups see it.

``HubFeatures`` compares the model's instantaneous hub speed with the measured one. On a
tooth-timed recording that leaves errors far above the sensor's noise (docs/model.md,
"Fitting through the sensors"; performance.md "Fitting"): the model's input is a
one-period average of the flywheel speed; the measured hub speed is such an average too;
from rest both pickups read nothing until their second edge, while the shafts already
turn and the damper's stick-slip state forms; and the model stopping at the span's end
cuts the hub sensor's last periods. ``SensedFeatures`` models them:

- input: the recorded flywheel speed inverted through its sensor (``sensors.deconvolve``);
- blind start (a recording that starts at 0): the flywheel speed before its first measured
  sample is free, piecewise linear through 0 at the start, one value every ``KNOT_S`` and
  the first measured speed (nuisance unknowns, relative to that speed, in [0, 1.5]);
- observation: the model's hub angle on a fine grid (``sensors.ANGLE_POINTS`` outputs an input
  interval) through the hub's sensor model (``sensors.measure``), compared per window of
  ``window_s`` as in ``HubFeatures`` (mean difference times sqrt(samples)); the model runs
  ``MARGIN_S`` past the span where the recording goes on;
- the hub windows start ``SKIP_S`` after the hub's first measured sample: before, the
  result depends on where the teeth sit at the start (each wheel's phase, unknown on a
  vehicle); after, it does not within the noise (measured, performance.md). The phases
  are taken as 0.

``input_noise``: the flywheel sensor's noise (its jitter and timer ticks), drawn afresh on
the model's flywheel angle and inverted like the recording, as input perturbations: the
fit maps each through the model to the unknowns, and adds their covariance to the one of
the residual (an errors-in-variables term; on the truth bags it is 1-8x the residual's).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import interrupt
from ..bag import BagError
from ..bag.reader import read_metadata
from ..estimator import Estimator
from ..models import frame as F
from ..params import DrivelineParams
from ..sensors import ANGLE_POINTS, ToothSensor, deconvolve, measure, travelled
from ..sensors.invert import CUTOFF_HZ, angle_of
from .features import WINDOW_S, Recording

SENSORS_KEY = "powertrain_sim.sensors"  # the synthesiser's record of its sensors
KNOT_S = 0.005  # s between the blind start's free speeds
MARGIN_S = 0.02  # s the model runs past the span
SKIP_S = 0.06  # s of hub windows left out after the hub's first measured sample
COARSE_STEP = 0.02  # the optimiser's first pass: a secant across the small jumps (solve.fit)
NOISE_DRAWS = 16  # input-noise perturbations for the errors-in-variables covariance


@dataclass(frozen=True)
class WheelSensors:
    """The flywheel's and the clutch hub's tooth sensors, with their noise (jitter, ticks)."""

    flywheel: ToothSensor
    hub: ToothSensor


def bag_sensors(bag: str | Path) -> WheelSensors | None:
    """The sensors a bag records in ``powertrain_sim.sensors`` (``synth vehicle``); None
    where it records none. A record that does not describe two sensors: ``BagError``."""
    raw = (read_metadata(Path(bag)).get("custom_data") or {}).get(SENSORS_KEY)
    if raw is None:
        return None
    try:
        spec = json.loads(raw)
        wheels = []
        for key in ("flywheel", "clutch_hub"):
            s = spec[key]
            wheels.append(ToothSensor(int(s["teeth"]), float(s.get("timer_resolution_s", 0.0)),
                                      float(s.get("jitter_s", 0.0)), None, str(s.get("stamp", "middle"))))
        return WheelSensors(*wheels)
    except (ValueError, KeyError, TypeError) as exc:
        raise BagError(f"{bag}: custom data {SENSORS_KEY} does not describe two tooth sensors "
                       f"({exc})") from None


def _noise_free(s: ToothSensor) -> ToothSensor:
    return ToothSensor(s.teeth, stamp=s.stamp)


class SensedFeatures:
    """The fit's residual through the sensor models (see the module doc)."""

    coarse_step = COARSE_STEP

    def __init__(self, rec: Recording, sensors: WheelSensors,
                 span: tuple[float, float] | None = None, window_s: float = WINDOW_S,
                 skip_s: float = SKIP_S, phases: tuple[float, float] = (0.0, 0.0)) -> None:
        """``phases``: the flywheel's and the hub's angle from a tooth at the start, a
        fraction of the pitch (unknown on a vehicle: 0 assumed, see the module doc)."""
        if not window_s > 0:
            raise ValueError(f"window {window_s!r} s: must be > 0")
        ns = np.asarray(rec.stamps_ns, dtype=np.int64)
        if ns.size < 8 or np.any(np.diff(ns) <= 0):
            raise ValueError(f"{rec.name}: the sensor model needs >= 8 increasing stamps")
        if not np.all(np.isfinite(rec.omega0)) or np.any(rec.omega0 < 0):
            raise ValueError(f"{rec.name}: the flywheel speed has missing or negative samples; "
                             "the sensor model needs a tooth-timed speed at every stamp")
        t = (ns - ns[0]) * 1e-9
        t0, t1 = span if span is not None else (0.0, float(t[-1]))
        hub = np.asarray(rec.hub, dtype=np.float64)
        seen = np.flatnonzero(np.nan_to_num(hub) > 0)
        start = max(t0, t[seen[0]] + skip_s if seen.size else t0)
        inside = (t >= start) & (t <= t1) & np.isfinite(hub)
        if inside.sum() < 2:
            raise ValueError(f"{rec.name}: the measured hub speed has fewer than two samples "
                             f"in {start:g}-{t1:g} s")
        run = t <= t1 + MARGIN_S
        self.window_s = float(window_s)
        self.fly_sensor, self.hub_sensor = _noise_free(sensors.flywheel), _noise_free(sensors.hub)
        self._noisy_fly = sensors.flywheel
        self._ns, self._t = ns[run], t[run]
        self._meas_fly = np.asarray(rec.omega0, dtype=np.float64)[run]
        self._phase_fly = phases[0] * self.fly_sensor.pitch_rad
        self._phase_hub = phases[1] * self.hub_sensor.pitch_rad
        dt = float(np.median(np.diff(t)))
        self._cutoff = min(CUTOFF_HZ, 0.4 / dt)  # a slow recording: below its Nyquist rate
        self._input = self._invert(self._meas_fly)
        self._first = int(np.argmax(self._meas_fly > 0)) if np.any(self._meas_fly > 0) else 0
        self._knots = (np.arange(KNOT_S, self._t[self._first] - 1e-9, KNOT_S) if self._first
                       else np.empty(0))
        self._idx = np.flatnonzero(inside)
        _, self._bin = np.unique(self._idx // max(1, round(window_s / dt)), return_inverse=True)
        self._count = np.bincount(self._bin).astype(np.float64)
        self._meas = np.bincount(self._bin, weights=hub[inside]) / self._count
        self.nuisance_names = [f"blind_start_speed_{k * 1e3:g}ms" for k in self._knots]
        self.nuisance_start = (self._knots / self._t[self._first]) ** 2 if self._first else np.empty(0)
        self.evaluations = 0

    def _invert(self, measured: np.ndarray) -> np.ndarray:
        return deconvolve(self.fly_sensor, self._ns, measured, cutoff_hz=self._cutoff,
                          phase_rad=self._phase_fly)

    @property
    def size(self) -> int:
        """Number of features (hub windows)."""
        return int(self._count.size)

    def nuisance_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """The blind start's speeds: 0 to 1.5 times the first measured speed."""
        return np.zeros(self._knots.size), np.full(self._knots.size, 1.5)

    def input_speed(self, nuisance: np.ndarray) -> np.ndarray:
        """The model's flywheel speed at the stamps: the inverted recording, and the blind
        start through its knots."""
        fly = self._input.copy()
        if self._first:
            tf, wf = self._t[self._first], self._meas_fly[self._first]
            fly[: self._first] = np.interp(self._t[: self._first], np.r_[0.0, self._knots, tf],
                                           np.r_[0.0, nuisance * wf, wf])
        return fly

    def residual(self, params: DrivelineParams, nuisance: np.ndarray | None = None,
                 input_change: np.ndarray | None = None) -> np.ndarray:
        """Per hub window: (measured - modelled mean hub speed) * sqrt(samples), rad/s."""
        interrupt.check()
        self.evaluations += 1
        fly = self.input_speed(self.nuisance_start if nuisance is None else nuisance)
        if input_change is not None:
            fly = fly + input_change
        est = Estimator(params, n_out=ANGLE_POINTS, average=False)
        frames = est.push_ns(self._ns, fly).frames
        assert est.origin_ns is not None
        angle = travelled(frames[:, F.THETA0] - frames[:, F.THETA01]) + self._phase_hub
        model = measure(self.hub_sensor, frames[:, F.T], angle, self._ns - est.origin_ns)[self._idx]
        return (self._meas - np.bincount(self._bin, weights=model) / self._count) * np.sqrt(self._count)

    def input_noise(self, nuisance: np.ndarray, draws: int = NOISE_DRAWS,
                    seed: int = 0) -> list[np.ndarray]:
        """Input perturbations from the flywheel sensor's noise (see the module doc); none
        where the sensor is noise-free."""
        s = self._noisy_fly
        if s.jitter_s == 0 and s.timer_resolution_s == 0:
            return []
        fly = self.input_speed(nuisance)
        tf, theta = angle_of(self._t, fly, self._phase_fly)
        rel = self._ns - self._ns[0]
        clean = self._invert(measure(self.fly_sensor, tf, theta, rel))
        out = []
        for k in range(draws):
            noisy = ToothSensor(s.teeth, s.timer_resolution_s, s.jitter_s, seed + k, s.stamp)
            du = self._invert(measure(noisy, tf, theta, rel)) - clean
            du[: self._first] = 0.0  # the blind start is the knots'
            out.append(du)
        return out
