"""Synthetic flywheel speed traces of a 4-cylinder engine start-up and shut-down.

The paper's measured input (its Fig. 4a) is not available; these traces reproduce its
described shape. The mean speed follows smooth segments; firing (and, while cranking,
compression) pulsations are added at engine orders 2, 4 and 6:

    omega0(t) = wbar(t) + sum_n A_n(wbar) sin(n theta_e(t) + phase_n),  theta_e = int wbar dt

The ripple amplitude falls with speed, A_n = a_n (w_ref / wbar)^k (k = 2 by default: a
torque ripple gives a speed ripple ~ 1/wbar, and the no-load torque ripple itself falls as
the run-up goes on), capped so that the sum of the A_n never exceeds ``cap`` wbar (the
speed never goes negative and the ripple vanishes at standstill). Defaults: 40, 12 and
4 rpm at orders 2, 4, 6 at the 750 rpm idle; cap 0.4.

Start-up (defaults): starter engages 0 -> 250 rpm in 0.05 s, cranks at 250 rpm until
0.23 s, runs up to 1600 rpm at 1.0 s (order 2 crosses the 12 Hz clutch mode at 360 rpm,
near 0.4 s), flares at 1600 rpm until 1.5 s, then settles exponentially (tau 0.5 s) to a
750 rpm idle (order 4 nears the 52 Hz mode from 3 s on). Shut-down: idle, ignition off at
0.5 s, run-down to rest over 1.2 s with compression pulses. ``ramp_trace``: a constant-rate
run-up or run-down with one order's ripple, for the SDOF bridge (study/sdof/bridge.py).
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

import numpy as np

RPM = 2.0 * np.pi / 60.0  # rad/s per rpm


@dataclass(frozen=True)
class FlywheelTrace:
    """Sampled flywheel speed: stamps t (s, increasing) and omega0 (rad/s)."""

    t: np.ndarray
    omega0: np.ndarray
    name: str = "trace"

    def __post_init__(self) -> None:
        t = np.asarray(self.t, dtype=np.float64)
        w = np.asarray(self.omega0, dtype=np.float64)
        if t.ndim != 1 or t.shape != w.shape or t.size < 2:
            raise ValueError(f"{self.name}: t and omega0 must be 1-D, equal length, >= 2 samples")
        t.flags.writeable = False
        w.flags.writeable = False
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "omega0", w)

    @property
    def rate_hz(self) -> float:
        """The mean sample rate (Hz)."""
        return float((self.t.size - 1) / (self.t[-1] - self.t[0]))


@dataclass(frozen=True)
class Pulsation:
    """Speed ripple amplitudes (rpm) at orders 2, 4, 6 at the reference speed (rpm)."""

    a2_rpm: float = 40.0
    a4_rpm: float = 12.0
    a6_rpm: float = 4.0
    ref_rpm: float = 750.0
    exponent: float = 2.0
    cap: float = 0.4
    phases: tuple[float, float, float] = (0.3, 1.0, 2.0)  # rad


def _smooth(u: np.ndarray) -> np.ndarray:
    """Quintic smoothstep 0 -> 1 on u in [0, 1], zero slope and curvature at both ends."""
    u = np.clip(u, 0.0, 1.0)
    return u**3 * (10.0 - 15.0 * u + 6.0 * u**2)


def _with_pulsation(t: np.ndarray, wbar: np.ndarray, pul: Pulsation, name: str) -> FlywheelTrace:
    theta_e = np.concatenate([[0.0], np.cumsum(0.5 * (wbar[1:] + wbar[:-1]) * np.diff(t))])
    amps = np.array([pul.a2_rpm, pul.a4_rpm, pul.a6_rpm]) * RPM
    with np.errstate(divide="ignore"):
        ratio = pul.ref_rpm * RPM / np.maximum(wbar, 1e-12)
        gain = np.where(wbar > 0, ratio**pul.exponent, 0.0)
    a = np.outer(gain, amps)  # (n, 3)
    total = a.sum(axis=1)
    limit = pul.cap * wbar
    scale = np.where(total > limit, limit / np.maximum(total, 1e-300), 1.0)
    a *= scale[:, None]
    w = wbar.copy()
    for j, order in enumerate((2, 4, 6)):
        w += a[:, j] * np.sin(order * theta_e + pul.phases[j])
    return FlywheelTrace(t, w, name)


def _time(duration_s: float, rate_hz: float) -> np.ndarray:
    if not (duration_s > 0 and rate_hz > 0):
        raise ValueError("duration and sample rate must be > 0")
    n = round(duration_s * rate_hz) + 1
    return np.arange(n) / rate_hz


def startup_trace(
    rate_hz: float = 1000.0,
    duration_s: float = 4.0,
    crank_rpm: float = 250.0,
    peak_rpm: float = 1600.0,
    idle_rpm: float = 750.0,
    t_engage: float = 0.05,
    t_fire: float = 0.23,
    t_peak: float = 1.0,
    t_fall: float = 1.5,
    tau_fall: float = 0.5,
    pulsation: Pulsation | None = None,
) -> FlywheelTrace:
    """A 4-cylinder start-up (see module doc), sampled at ``rate_hz``."""
    t = _time(duration_s, rate_hz)
    rpm = crank_rpm * _smooth(t / t_engage)
    rpm += (peak_rpm - crank_rpm) * _smooth((t - t_fire) / (t_peak - t_fire))
    after = t > t_fall
    rpm[after] = idle_rpm + (peak_rpm - idle_rpm) * np.exp(-(t[after] - t_fall) / tau_fall)
    return _with_pulsation(t, rpm * RPM, pulsation or Pulsation(), "startup")


def rattle_startup_trace(rate_hz: float = 1000.0, duration_s: float = 1.5) -> FlywheelTrace:
    """Rattle-heavy start-up (issue 12's second benchmark input): cranking at 180 rpm instead
    of 250 and 1.5x the ripple (60/18/6 rpm at idle): longer near the 12 Hz clutch mode,
    harder gear impacts. Shipped as ``tests/data/startup_rattle.csv`` (0-1.5 s, 1 kHz)."""
    tr = startup_trace(rate_hz=rate_hz, duration_s=duration_s, crank_rpm=180.0,
                       pulsation=Pulsation(a2_rpm=60.0, a4_rpm=18.0, a6_rpm=6.0))
    return FlywheelTrace(tr.t, tr.omega0, "startup_rattle")


def shutdown_trace(
    rate_hz: float = 1000.0,
    duration_s: float = 3.0,
    idle_rpm: float = 750.0,
    t_off: float = 0.5,
    t_stop: float = 1.2,
    pulsation: Pulsation | None = None,
) -> FlywheelTrace:
    """A 4-cylinder shut-down from idle to rest (see module doc)."""
    t = _time(duration_s, rate_hz)
    rpm = idle_rpm * (1.0 - _smooth((t - t_off) / t_stop))
    return _with_pulsation(t, rpm * RPM, pulsation or Pulsation(), "shutdown")


def ramp_trace(
    rpm_start: float,
    rpm_end: float,
    rpm_per_s: float,
    order: int = 2,
    ripple_rpm: float = 40.0,
    settle_s: float = 0.0,
    hold_s: float = 0.0,
    rate_hz: float = 2000.0,
) -> FlywheelTrace:
    """A constant-rate run-up (or run-down) with ripple at one engine order only.

    The mean speed holds rpm_start for settle_s, changes at rpm_per_s (> 0 up, < 0 down)
    to rpm_end, and holds that for hold_s. The ripple of ``order`` (2, 4 or 6) has ``ripple_rpm`` at 750 rpm
    and falls as 1 / speed (``Pulsation`` exponent 1): a constant torque ripple, so the
    ripple of the flywheel acceleration, the SDOF's excitation, keeps one amplitude.
    """
    if order not in (2, 4, 6):
        raise ValueError(f"order {order}: the 4-cylinder traces have orders 2, 4, 6")
    if not (rpm_start > 0 and rpm_end > 0 and settle_s >= 0 and hold_s >= 0):
        raise ValueError("rpm_start, rpm_end must be > 0, settle_s and hold_s >= 0")
    if not (rpm_end - rpm_start) * rpm_per_s > 0:
        raise ValueError(f"rpm_per_s = {rpm_per_s} cannot go from {rpm_start} to {rpm_end} rpm")
    ramp_s = (rpm_end - rpm_start) / rpm_per_s
    t = _time(settle_s + ramp_s + hold_s, rate_hz)
    rpm = rpm_start + rpm_per_s * np.clip(t - settle_s, 0.0, ramp_s)
    a2, a4, a6 = (ripple_rpm if n == order else 0.0 for n in (2, 4, 6))
    pulsation = Pulsation(a2_rpm=a2, a4_rpm=a4, a6_rpm=a6, exponent=1.0)
    return _with_pulsation(t, rpm * RPM, pulsation, f"ramp_order{order}")


def load_trace(path: str | Path) -> FlywheelTrace:
    """Read a CSV with a header ``t_s,omega0_rad_s`` (or ``t_s,omega0_rpm``)."""
    path = Path(path)
    try:
        with path.open(newline="", encoding="utf-8") as fh:
            rows = list(csv.reader(fh))
    except OSError as exc:
        raise ValueError(f"{path}: cannot read ({exc.strerror})") from None
    if not rows or [c.strip() for c in rows[0]] not in (
        ["t_s", "omega0_rad_s"], ["t_s", "omega0_rpm"]
    ):
        raise ValueError(f"{path}: expected a header 't_s,omega0_rad_s' or 't_s,omega0_rpm'")
    try:
        data = np.array([[float(c) for c in r] for r in rows[1:] if r], dtype=np.float64)
    except ValueError:
        raise ValueError(f"{path}: every row after the header must hold two numbers") from None
    if data.ndim != 2 or data.shape[1] != 2 or data.shape[0] < 2:
        raise ValueError(f"{path}: need at least two rows of two numbers")
    w = data[:, 1] * (RPM if rows[0][1].strip() == "omega0_rpm" else 1.0)
    return FlywheelTrace(data[:, 0], w, path.stem)
