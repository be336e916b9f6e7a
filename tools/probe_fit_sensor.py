"""Probe (not the shipped fit): the bundled truth bags fitted with the sensor as the
observation model and the state at the span's start fitted along (docs/performance.md,
"Fitting: three truth cases", the probe of 2026-12-24).

    .venv/bin/python tools/probe_fit_sensor.py [T0 T1]      (default span 0.1 0.35 s)
    .venv/bin/python tools/probe_fit_sensor.py rest [T1]    (from rest, 0 to T1, default 0.35 s)
    .venv/bin/python tools/probe_fit_sensor.py knots [T1]   (from rest, the blind start in knots)

For each of bags/truth_a, _b, _c: the base is the bag's truth.yaml with phi_I_d, K_II_c and
T_D2 at the config's values. The model is driven by the bag's (tooth-timed) flywheel speed
from T0, its state there the drag equilibrium with theta01 and omega1 free (two nuisance
unknowns); its hub angle, on the synthesiser's fine grid (truth.FINE), goes through the
bag's hub sensor (its teeth and stamp, no jitter) and is compared with the measured hub
speed in the fit's 5 ms windows. Prints one JSON line per bag: fitted, sigma (from the
residual, as ``fit``), z = (fitted - truth) / sigma, the residual rms.

``rest``: the model starts at rest at the recording's start instead, and the flywheel
speed the pickup could not see (zero until its first tooth period) is taken as
w(t) = w_first (t / t_first)^m up to the first measured sample, m fitted along (one
nuisance unknown instead of the state). ``knots``: that speed piecewise linear instead,
through 0 at the start, a free value every 5 ms (relative to w_first) and w_first.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import yaml
from scipy.optimize import least_squares

from powertrain_sim.estimator import Estimator
from powertrain_sim.fit.features import HubFeatures, read_recording, within
from powertrain_sim.models import fourdof
from powertrain_sim.models import frame as F
from powertrain_sim.params import load_params
from powertrain_sim.sensors import ToothSensor, measure
from powertrain_sim.truth import FINE, travelled

ROOT = Path(__file__).resolve().parents[1] / "src/powertrain_sim/data"
FREE = ("phi_I_d", "K_II_c", "T_D2")
BACK_S = 0.02  # s of angle before T0 at the initial speed: the model's sensor is not blind at T0


def probe(name: str, span: tuple[float, float], blind: str = "") -> dict[str, object]:
    """``blind``: '' (start at span[0], state fitted), 'rest' or 'knots' (from rest)."""
    from_rest = bool(blind)
    bag = ROOT / "bags" / name
    truth = load_params(bag / "truth.yaml")
    config = load_params(ROOT / "config/truck_4dof.yaml")
    base = truth.replace(**{k: getattr(config, k) for k in FREE})
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    hub_sensor = json.loads(meta["custom_data"]["powertrain_sim.sensors"])["clutch_hub"]
    sensor = ToothSensor(hub_sensor["teeth"], stamp=hub_sensor["stamp"])
    rec = within(read_recording(bag), span)
    feats = HubFeatures(rec)
    scale = np.array([getattr(base, k) for k in FREE])
    hub0 = float(np.nanmean(rec.hub[:3]))
    t_rec = (rec.stamps_ns - rec.stamps_ns[0]) * 1e-9
    first = int(np.argmax(rec.omega0 > 0))  # the first sample the pickup measured
    knots = np.arange(0.005, t_rec[first] - 1e-9, 0.005)  # s, the blind start's knots

    def rest_hub(z: np.ndarray) -> np.ndarray:
        p = base.replace(**{k: float(v) for k, v in zip(FREE, z[:3] * scale, strict=True)})
        fly = rec.omega0.copy()
        w1, t1 = rec.omega0[first], t_rec[first]
        if blind == "knots":
            fly[:first] = np.interp(t_rec[:first], np.r_[0.0, knots, t1], np.r_[0.0, z[3:] * w1, w1])
        else:
            fly[:first] = w1 * (t_rec[:first] / t1) ** z[3]
        est = Estimator(p, n_out=FINE, average=False)
        frames = est.push_ns(rec.stamps_ns, fly).frames
        angle = travelled(frames[:, F.THETA0] - frames[:, F.THETA01])
        assert est.origin_ns is not None
        return measure(sensor, frames[:, F.T], angle, rec.stamps_ns - est.origin_ns)

    def model_hub(z: np.ndarray) -> np.ndarray:
        if from_rest:
            return rest_hub(z)
        p = base.replace(**{k: float(v) for k, v in zip(FREE, z[:3] * scale, strict=True)})
        theta01, omega1 = 0.01 * z[3], hub0 + z[4]
        est = Estimator(p, n_out=FINE, average=False)
        est.push_ns(rec.stamps_ns[:1], rec.omega0[:1])
        x = fourdof.equilibrium(p, float(rec.omega0[0]))
        x[0], x[4], x[5] = theta01, omega1, omega1
        x[6], x[7] = -p.ratio_head * omega1, p.ratio_out * omega1
        est.stepper.set_state(x)
        frames = np.concatenate([est.stepper.frame_now(),
                                 est.push_ns(rec.stamps_ns[1:], rec.omega0[1:]).frames])
        t = np.r_[frames[0, F.T] - BACK_S, frames[:, F.T]]
        angle = travelled(frames[:, F.THETA0] - frames[:, F.THETA01])
        angle = np.r_[angle[0] - max(omega1, 1.0) * BACK_S, angle]
        assert est.origin_ns is not None
        return measure(sensor, t, angle, rec.stamps_ns - est.origin_ns)

    def residual(z: np.ndarray) -> np.ndarray:
        model = model_hub(z)[feats._has]
        return (feats._meas - np.bincount(feats._bin, weights=model) / feats._count) * feats._weight

    if blind == "knots":  # (scales..., knot values relative to w_first)
        k0 = (knots / t_rec[first]) ** 2.3
        starts = [np.r_[[s] * 3, k0] for s in (0.85, 1.0, 1.15)]
        bounds = (np.r_[[0.2] * 3, [0.0] * knots.size], np.r_[[5.0] * 3, [1.5] * knots.size])
    elif from_rest:  # (scales..., m)
        starts = [np.array([s, s, s, m]) for s in (0.85, 1.0, 1.15) for m in (2.0, 3.0)]
        bounds = ([0.2] * 3 + [1.0], [5] * 3 + [6.0])
    else:  # (scales..., theta01 in units of 10 mrad, omega1 - the first hub speed)
        starts = [np.array([s, s, s, th, 0.0]) for th in (-2.0, 0.0, 2.0, 4.0)
                  for s in (0.85, 1.0, 1.15)]
        bounds = ([0.2] * 3 + [-10, -20], [5] * 3 + [10, 20])
    best = None
    for z0 in starts:
        trial = least_squares(residual, z0, diff_step=1e-3, bounds=bounds)
        if best is None or trial.cost < best.cost:
            best = trial
    assert best is not None
    jac, m = best.jac, best.fun.size
    n = jac.shape[1]
    sigma = np.sqrt(np.diag(2 * best.cost / (m - n) * np.linalg.pinv(jac.T @ jac)))
    out: dict[str, object] = {"bag": name, "span_s": list(span),
                              "blind_start": blind or "state at the span's start fitted",
                              "residual_rms_rad_s": float(np.sqrt(2 * best.cost / feats._count.sum()))}
    for i, k in enumerate(FREE):
        v, sd, tv = best.x[i] * scale[i], sigma[i] * scale[i], getattr(truth, k)
        out[k] = {"truth": tv, "fitted": round(float(v), 6), "sigma": round(float(sd), 6),
                  "z": round(float((v - tv) / sd), 2)}
    return out


if __name__ == "__main__":
    args = sys.argv[1:]
    mode = args[0] if args and args[0] in ("rest", "knots") else ""
    if mode:
        span = (0.0, float(args[1]) if len(args) > 1 else 0.35)
    else:
        span = (float(args[0]), float(args[1])) if len(args) > 1 else (0.1, 0.35)
    for bag_name in ("truth_a", "truth_b", "truth_c"):
        print(json.dumps(probe(bag_name, span, mode)), flush=True)
