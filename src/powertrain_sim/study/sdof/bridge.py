"""Dimensional bridge: vehicle parameters and an engine ramp <-> the SDOF's eta, Tp, Th, zeta, alpha.

The 2DOF model, Eq. (10), written for theta01 = theta0 - theta1 with the flywheel speed
omega0 = wbar(t) + A sin(n theta_e) as the input, reads

    I theta01'' + C01 theta01' + T01(theta01, theta01') = T_D + I wbar' + I A n wbar cos(n theta_e)

(the A' term is dropped: slow ramp). Scaling time by the drive-side clutch mode
omega1 = sqrt(K_II_d / I) and angle by the stage-I/II boundary phi = phi_I_d gives Eq. (20)
with (EQUATIONS.md Sec. 6 scalings, torques per unit inertia):

    eta = K_I / K_II_d            zeta = C01 / (2 I omega1)
    Tp  = Tp / (I phi omega1^2)    Th = H / (I phi omega1^2),  H = (H_I + H_II_d) / 2
    gamma_a = A n wbar / (phi omega1^2)   alpha = n d(wbar)/dt / omega1^2
    Omega = n wbar / omega1        theta = theta01 / phi

Choices where the SDOF is narrower than the vehicle (stated, not hidden):
- the SDOF damper is symmetric with one hysteresis height: Th takes the mean of the two
  stages that an orbit about the I/II boundary visits (stage I and drive stage II);
- the SDOF sits at theta_m = 1 (gamma_m = eta, the paper's choice); the vehicle's mean
  damper angle under its mean load T_D + I wbar' is reported beside it
  (``theta_m_vehicle``), and where it is far from 1 the SDOF does not represent the vehicle;
- the smoothing scales map like the angle and speed (the same law, not a new one);
- ``ramp_trace`` makes A n wbar constant (ripple ~ 1 / speed), so gamma_a is constant as in
  Eq. (20).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.signal import hilbert

from ...estimator import Estimator
from ...models import frame as F
from ...models.fourdof import damper_angle
from ...models.sdof import SdofParams
from ...params import DrivelineParams
from ...signals.inputs import RPM, Pulsation, ramp_trace
from .formulas import emax_formula, omega_p_formula
from .sweep import PAD_PERIODS, default_ends, default_settle_time, run_sweep


@dataclass(frozen=True)
class VehicleSdof:
    """A vehicle and an engine ramp in SDOF terms, with the scales to go back."""

    params: SdofParams
    alpha: float
    omega1: float  # rad/s, drive-side clutch mode of the 2DOF model
    phi: float  # rad, the stage-I/II boundary (drive side)
    inertia: float  # kg m^2, Eq. (10) reduced inertia
    order: int
    theta_m_vehicle: float  # mean damper angle under the ramp's mean load, over phi

    def angle_rad(self, theta: float) -> float:
        return theta * self.phi

    def engine_rpm(self, omega: float) -> float:
        """Mean engine speed at which order ``order`` excites at dimensionless Omega."""
        return omega * self.omega1 / (self.order * RPM)

    def vehicle(self) -> dict[str, float]:
        """Back to physical units: the damper, damping and ramp these SDOF values stand for."""
        s = self.inertia * self.phi * self.omega1**2  # N m per unit dimensionless torque
        p = self.params
        return {"K_II_d": self.inertia * self.omega1**2, "K_I": p.eta * self.inertia * self.omega1**2,
                "Tp": p.Tp * s, "H_mean": p.Th * s, "C01": 2.0 * p.zeta * self.inertia * self.omega1,
                "rpm_per_s": self.alpha * self.omega1**2 / (self.order * RPM),
                "ripple_accel_rad_s2": p.gamma_a * self.phi * self.omega1**2}


def to_sdof(v: DrivelineParams, order: int, rpm_per_s: float,
            ripple_rpm: float = 40.0) -> VehicleSdof:
    """Map the vehicle and a ramp at ``rpm_per_s`` with ``ripple_rpm`` at 750 rpm (module doc)."""
    if not (math.isfinite(rpm_per_s) and rpm_per_s != 0):
        raise ValueError(f"rpm_per_s = {rpm_per_s}: must be finite and non-zero")
    if order < 1:
        raise ValueError(f"order {order}: must be >= 1")
    inertia, phi = v.I_reduced, v.phi_I_d
    w1 = math.sqrt(v.K_II_d / inertia)
    scale = inertia * phi * w1**2
    # A n wbar: constant, since ramp_trace's ripple falls as 1 / speed from Pulsation.ref_rpm
    accel_ripple = ripple_rpm * RPM * Pulsation().ref_rpm * RPM * order
    p = SdofParams(eta=v.K_I / v.K_II_d, Tp=v.Tp / scale, Th=0.5 * (v.H_I + v.H_II_d) / scale,
                   gamma_a=accel_ripple / (phi * w1**2), zeta=v.C01 / (2.0 * inertia * w1),
                   eps_theta=v.eps_theta01 / phi, eps_dtheta=v.eps_dtheta01 / (phi * w1))
    mean_load = v.T_D_reduced + inertia * rpm_per_s * RPM
    return VehicleSdof(p, order * rpm_per_s * RPM / w1**2, w1, phi, inertia, order,
                       damper_angle(v, mean_load) / phi)


@dataclass(frozen=True)
class BridgeResult:
    """Predicted (Eqs. 46-48), SDOF-swept and 2DOF-simulated peak, in physical units."""

    mapped: VehicleSdof
    formula: tuple[float, float]  # Emax, Omega_p (dimensionless)
    sweep: tuple[float, float]
    twodof_Emax_rad: float
    twodof_rpm: float
    twodof_theta_m_rad: float

    def to_json(self) -> dict[str, Any]:
        m = self.mapped
        p = m.params

        def physical(e: float, w: float) -> dict[str, float]:
            return {"Emax": e, "Omega_p": w, "Emax_rad": m.angle_rad(e),
                    "amplitude_rad": m.angle_rad(e - p.theta_m), "peak_rpm": m.engine_rpm(w)}

        return {"sdof": {"eta": p.eta, "Tp": p.Tp, "Th": p.Th, "gamma_a": p.gamma_a,
                         "zeta": p.zeta, "alpha": m.alpha, "theta_m_vehicle": m.theta_m_vehicle},
                "scales": {"omega1_rad_s": m.omega1, "omega1_hz": m.omega1 / (2 * math.pi),
                           "phi_rad": m.phi, "inertia_kg_m2": m.inertia, "order": m.order},
                "formula": physical(*self.formula), "sdof_sweep": physical(*self.sweep),
                "twodof": {"Emax_rad": self.twodof_Emax_rad,
                           "amplitude_rad": self.twodof_Emax_rad - self.twodof_theta_m_rad,
                           "theta_m_rad": self.twodof_theta_m_rad, "peak_rpm": self.twodof_rpm}}


def twodof_envelope(v: DrivelineParams, m: VehicleSdof, rpm_per_s: float,
                    ripple_rpm: float = 40.0) -> tuple[float, float, float]:
    """Run the 2DOF model over the ramp that spans the SDOF's default sweep; returns
    (Emax rad, mean engine rpm at Emax, theta_m rad): E = theta_m + |H[theta01 - theta_m]|
    with theta_m the static damper angle under the ramp's mean load."""
    lo, hi = default_ends(m.alpha)
    settle_s = default_settle_time(m.params) / m.omega1
    ramp_s = (m.engine_rpm(hi) - m.engine_rpm(lo)) / rpm_per_s
    hold_s = PAD_PERIODS * 2.0 * math.pi / (hi * m.omega1)  # the Hilbert edge falls in it
    trace = ramp_trace(m.engine_rpm(lo), m.engine_rpm(hi), rpm_per_s, m.order, ripple_rpm,
                       settle_s, hold_s)
    theta01 = Estimator(v, model="2dof").push(trace.t, trace.omega0).frames[:, F.THETA01]
    theta_m = m.theta_m_vehicle * m.phi
    env = theta_m + np.abs(hilbert(theta01 - theta_m))
    ramp = (trace.t >= settle_s) & (trace.t <= settle_s + ramp_s)  # settling, hold excluded
    k = int(np.argmax(np.where(ramp, env, -np.inf)))
    rpm = m.engine_rpm(lo) + rpm_per_s * (trace.t[k] - settle_s)
    return float(env[k]), float(rpm), theta_m


def bridge(v: DrivelineParams, order: int, rpm_per_s: float, ripple_rpm: float = 40.0) -> BridgeResult:
    """Formulas and SDOF sweep for the mapped vehicle, beside the 2DOF simulation."""
    m = to_sdof(v, order, rpm_per_s, ripple_rpm)
    r = run_sweep(m.params, m.alpha)
    e2, rpm2, th_m = twodof_envelope(v, m, rpm_per_s, ripple_rpm)
    return BridgeResult(m, (emax_formula(m.params, m.alpha), omega_p_formula(m.params, m.alpha)),
                        (r.Emax, r.Omega_p), e2, rpm2, th_m)
