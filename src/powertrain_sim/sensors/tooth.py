"""A tooth-timing speed sensor (docs/model.md, "Speed sensors").

A wheel of N equally spaced teeth turns with the shaft; the pickup gives an edge each time
a tooth passes, and a free-running capture timer of resolution ``timer_resolution_s``
stamps it. With the true angle history theta(t) (non-decreasing, rad):

- tooth passing times: t_k = theta^-1(k 2 pi / N), by linear inverse interpolation of the
  finely sampled theta(t);
- jitter (pickup noise, tooth spacing error): t_k + e_k, e_k ~ N(0, jitter_s^2), independent;
- quantisation: the timer counts whole ticks, c_k = floor(t_k / res), t_k = c_k res;
- speed per tooth period: w_k = (2 pi / N) / (t_k - t_{k-1}). Without jitter and
  quantisation this is exactly the mean of omega over [t_{k-1}, t_k] (the angle turned
  over the time taken): a moving average over one tooth period T_k;
- stamp: the period's middle (t_{k-1} + t_k) / 2 (default: the moving average is then
  symmetric about its stamp, zero phase lag) or its end t_k (``stamp="end"``: causal, as an
  ECU publishes it; a delay of T/2, i.e. a phase lag of pi f T at frequency f);
- resampling onto the output stamps: linear interpolation between the per-tooth speeds;
  before the first per-tooth speed the output is 0 (no two edges yet); after the last
  edge, at time t, at most one tooth over the time since it, min(w_last, (2 pi/N)/(t - t_last))
  (a shaft coming to rest reads as slowing down, as a real decoder's timeout does).

For a speed omega = wbar + a sin(2 pi f t) with a << wbar (T ~ 2 pi / (N wbar)) the
one-period average gives a sinc(f T) sin(2 pi f (t - T/2)) about the period's end, with
sinc(x) = sin(pi x) / (pi x): amplitude attenuated by sinc(f T), delay T/2.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

TWO_PI = 2.0 * np.pi
STAMPS = ("middle", "end")
#: points of an angle history per sample interval given to ``measure`` (20 kHz at 1 kHz):
#: the synthesiser's true angles, the inversion's and the fit's modelled ones
ANGLE_POINTS = 20


def travelled(theta: np.ndarray) -> np.ndarray:
    """The angle a direction-blind pickup sees: theta[0] plus the integral of |dtheta|."""
    return theta[0] + np.concatenate([[0.0], np.cumsum(np.abs(np.diff(theta)))])


@dataclass(frozen=True)
class ToothSensor:
    """teeth per revolution, capture-timer resolution (s; 0: exact), edge jitter (s rms;
    0: none), seed of the jitter (None: fresh each call), where a speed is stamped."""

    teeth: int
    timer_resolution_s: float = 0.0
    jitter_s: float = 0.0
    seed: int | None = None
    stamp: str = "middle"

    def __post_init__(self) -> None:
        if isinstance(self.teeth, bool) or not isinstance(self.teeth, (int, np.integer)) \
                or self.teeth < 1:
            raise ValueError(f"teeth must be a whole number >= 1, got {self.teeth!r}")
        for name in ("timer_resolution_s", "jitter_s"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and 0.0 <= v < np.inf):
                raise ValueError(f"{name} must be >= 0 and finite, got {v!r}")
        if self.stamp not in STAMPS:
            raise ValueError(f"stamp must be one of {STAMPS}, got {self.stamp!r}")

    @property
    def pitch_rad(self) -> float:
        """The angle between two teeth (rad)."""
        return TWO_PI / self.teeth


def tooth_times(sensor: ToothSensor, t_s: np.ndarray, theta_rad: np.ndarray) -> np.ndarray:
    """Edge times (s) as the timer captures them: inverse interpolation, jitter, quantisation."""
    t = np.asarray(t_s, dtype=np.float64)
    th = np.asarray(theta_rad, dtype=np.float64)
    if t.ndim != 1 or t.shape != th.shape or t.size < 2:
        raise ValueError("t_s and theta_rad must be 1-D arrays of equal length >= 2")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(th))):
        raise ValueError("t_s and theta_rad must be finite")
    if np.any(np.diff(t) <= 0):
        raise ValueError("t_s must increase")
    if np.any(np.diff(th) < 0):
        raise ValueError("theta_rad must not decrease (a tooth sensor sees no direction)")
    p = sensor.pitch_rad
    k = np.arange(np.floor(th[0] / p) + 1, np.floor(th[-1] / p) + 1)
    if k.size == 0:
        return np.empty(0)
    # inverse interpolation: on a flat stretch (rest) np.interp takes the last of equal
    # angles; a tooth angle is crossed where theta rises through it
    edges = np.interp(k * p, th, t)
    if sensor.jitter_s > 0:
        rng = np.random.default_rng(sensor.seed)
        edges = edges + rng.normal(0.0, sensor.jitter_s, edges.size)
    if sensor.timer_resolution_s > 0:
        edges = np.floor(edges / sensor.timer_resolution_s) * sensor.timer_resolution_s
    return np.sort(edges)  # jitter larger than a tooth period could reorder two edges


def tooth_speeds(sensor: ToothSensor, t_s: np.ndarray,
                 theta_rad: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per-tooth speeds: (stamps s, speeds rad/s, edge times s). Periods that the timer
    could not resolve (two edges on one tick) are left out."""
    edges = tooth_times(sensor, t_s, theta_rad)
    if edges.size < 2:
        return np.empty(0), np.empty(0), edges
    period = np.diff(edges)
    ok = period > 0
    w = sensor.pitch_rad / period[ok]
    stamps = (edges[1:] if sensor.stamp == "end" else 0.5 * (edges[1:] + edges[:-1]))[ok]
    return stamps, w, edges


def measure(sensor: ToothSensor, t_s: np.ndarray, theta_rad: np.ndarray,
            out_stamps_ns: np.ndarray) -> np.ndarray:
    """The speed (rad/s) the sensor reports at each output stamp (int64 ns, on the same time
    base as ``t_s``), from a finely sampled true angle history theta(t_s) (rad)."""
    out_ns = np.asarray(out_stamps_ns)
    if out_ns.ndim != 1 or not np.issubdtype(out_ns.dtype, np.integer):
        raise ValueError("out_stamps_ns must be a 1-D integer (ns) array")
    t_out = out_ns.astype(np.int64) * 1e-9
    stamps, w, edges = tooth_speeds(sensor, t_s, theta_rad)
    out = np.zeros(t_out.size)
    if w.size == 0:
        return out
    inside = t_out >= stamps[0]
    out[inside] = np.interp(t_out[inside], stamps, w)
    after = t_out > edges[-1]
    if after.any():
        bound = sensor.pitch_rad / (t_out[after] - edges[-1])
        out[after] = np.minimum(np.interp(t_out[after], stamps, w), bound)
    return out
