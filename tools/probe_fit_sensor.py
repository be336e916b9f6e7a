"""Probe (not the shipped fit): the bundled truth bags fitted through the speed sensors
(docs/performance.md, "Fitting: three truth cases", the probes of 2026-12-24).

    .venv/bin/python tools/probe_fit_sensor.py [T1] [--input deconvolved|measured|true]
                                               [--phase-hub X] [--phase-flywheel X]

For each of bags/truth_a, _b, _c: the base is the bag's truth.yaml with phi_I_d, K_II_c and
T_D2 at the config's values. The model starts at rest at the recording's start and runs to
T1 (default 0.35 s) plus MARGIN_S, so that the sensor's last periods inside the span see
its angle. Its input: the bag's flywheel speed inverted through the flywheel's sensor
(``sensors.deconvolve``, default), as measured, or the synthesiser's true input (``true``,
a reference only a truth bag has); before the first measured sample (the pickup's blind
start) a free speed every 5 ms (nuisance unknowns). Its hub angle, on the synthesiser's
fine grid, goes through the bag's hub sensor (teeth and stamp, no jitter) and is compared
with the measured hub speed in 5 ms windows. The wheels' phases (angle from a tooth at the
start) are the synthesiser's, 0, unless given (a fraction of the pitch): on a vehicle they
are unknown, and the fitted-phase variant did not converge (performance.md). The
optimiser: a first pass of relative step 0.02 from three starts, then 1e-3 from the best.
Prints per bag one JSON line: fitted, sigma (central differences of 1 %, as ``fit``),
z = (fitted - truth) / sigma, the residual rms.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import yaml
from scipy.optimize import least_squares

from powertrain_sim.estimator import Estimator
from powertrain_sim.fit.features import read_recording
from powertrain_sim.models import frame as F
from powertrain_sim.params import load_params
from powertrain_sim.sensors import ANGLE_POINTS as FINE
from powertrain_sim.sensors import ToothSensor, deconvolve, measure, travelled
from powertrain_sim.sensors.invert import angle_of
from powertrain_sim.signals.inputs import startup_trace

ROOT = Path(__file__).resolve().parents[1] / "src/powertrain_sim/data"
FREE = ("phi_I_d", "K_II_c", "T_D2")
MARGIN_S, WINDOW, KNOT_S = 0.02, 5, 0.005


def probe(name: str, t1: float, source: str, ph_hub: float, ph_fly: float,
          noise_runs: int = 0, skip: float = 0.0) -> dict[str, object]:
    bag = ROOT / "bags" / name
    truth = load_params(bag / "truth.yaml")
    config = load_params(ROOT / "config/truck_4dof.yaml")
    base = truth.replace(**{k: getattr(config, k) for k in FREE})
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    spec = json.loads(meta["custom_data"]["powertrain_sim.sensors"])
    hub_s = ToothSensor(spec["clutch_hub"]["teeth"], stamp=spec["clutch_hub"]["stamp"])
    fly_s = ToothSensor(spec["flywheel"]["teeth"], stamp=spec["flywheel"]["stamp"])
    full = read_recording(bag)
    ns_all = full.stamps_ns
    n = int(np.searchsorted(ns_all, ns_all[0] + round(t1 * 1e9), side="right"))
    nm = min(ns_all.size, n + round(MARGIN_S * 1e3))
    ns = ns_all[:nm]
    t = (ns - ns[0]) * 1e-9
    raw = full.omega0[:nm]
    first = int(np.argmax(raw > 0))
    if source == "true":
        w_in = startup_trace(rate_hz=1000.0, duration_s=2.0).omega0[:nm]
    elif source == "measured":
        w_in = raw.copy()
    else:
        w_in = deconvolve(fly_s, ns_all, full.omega0, phase_rad=ph_fly * fly_s.pitch_rad)[:nm]
    knots = np.arange(KNOT_S, t[first] - 1e-9, KNOT_S) if source != "true" else np.empty(0)
    has = np.isfinite(full.hub[:n]) & (t[:n] >= skip)
    _, bins = np.unique(np.arange(n)[has] // WINDOW, return_inverse=True)
    count = np.bincount(bins).astype(np.float64)
    meas = np.bincount(bins, weights=full.hub[:n][has]) / count
    scale = np.array([getattr(base, k) for k in FREE])

    def residual(z: np.ndarray, du: np.ndarray | None = None) -> np.ndarray:
        p = base.replace(**{k: float(v) for k, v in zip(FREE, z[:3] * scale, strict=True)})
        fly = w_in.copy() if du is None else w_in + du
        if knots.size:
            fly[:first] = np.interp(t[:first], np.r_[0.0, knots, t[first]],
                                    np.r_[0.0, z[3:] * raw[first], raw[first]])
        est = Estimator(p, n_out=FINE, average=False)
        frames = est.push_ns(ns, fly).frames
        assert est.origin_ns is not None
        angle = travelled(frames[:, F.THETA0] - frames[:, F.THETA01]) + ph_hub * hub_s.pitch_rad
        model = measure(hub_s, frames[:, F.T], angle, ns - est.origin_ns)[:n][has]
        return (meas - np.bincount(bins, weights=model) / count) * np.sqrt(count)

    k0 = (knots / t[first]) ** 2 if knots.size else knots
    bounds = (np.r_[[0.2] * 3, [0.0] * knots.size], np.r_[[5.0] * 3, [1.5] * knots.size])
    coarse = min((least_squares(residual, np.r_[[s] * 3, k0], diff_step=0.02, bounds=bounds)
                  for s in (0.85, 1.0, 1.15)), key=lambda r: r.cost)
    best = least_squares(residual, coarse.x, diff_step=1e-3, bounds=bounds)
    x = best.x
    cols = []
    for j in range(x.size):
        h = 1e-2 * max(1.0, abs(x[j]))
        xp, xm = x.copy(), x.copy()
        xp[j] = min(x[j] + h, bounds[1][j])
        xm[j] = max(x[j] - h, bounds[0][j])
        cols.append((residual(xp) - residual(xm)) / (xp[j] - xm[j]))
    jac = np.column_stack(cols)
    cov = 2 * best.cost / (best.fun.size - x.size) * np.linalg.pinv(jac.T @ jac)
    if noise_runs and source == "deconvolved":
        # the flywheel sensor's noise through the inversion and the model: fresh edge jitter
        # and ticks (the bag's spec) on the model's flywheel angle, inverted, the residual's
        # change mapped to the unknowns (first order); its covariance added
        fspec = spec["flywheel"]
        fly = w_in.copy()
        if knots.size:
            fly[:first] = np.interp(t[:first], np.r_[0.0, knots, t[first]],
                                    np.r_[0.0, x[3:] * raw[first], raw[first]])
        tf, theta = angle_of(t, fly, ph_fly * fly_s.pitch_rad)
        clean = deconvolve(fly_s, ns, measure(fly_s, tf, theta, ns - ns[0]))
        r0, pj = residual(x), np.linalg.pinv(jac)
        dx = []
        for k in range(noise_runs):
            noisy = ToothSensor(fly_s.teeth, fspec["timer_resolution_s"], fspec["jitter_s"], 1000 + k,
                                fly_s.stamp)
            du = deconvolve(fly_s, ns, measure(noisy, tf, theta, ns - ns[0])) - clean
            du[:first] = 0.0
            dx.append(-pj @ (residual(x, du) - r0))
        d = np.array(dx)
        cov_in = d.T @ d / len(dx)  # the mean square, as fit/solve.py's input_covariance
        ratio = np.sqrt(np.diag(cov_in)[:3] / np.diag(cov)[:3])
        print("  input-noise sigma / residual sigma:", np.round(ratio, 2), flush=True)
        cov = cov + cov_in
    sigma = np.sqrt(np.diag(cov))
    out: dict[str, object] = {"bag": name, "span_s": [0.0, t1], "input": source,
                              "phase_hub": ph_hub, "phase_flywheel": ph_fly,
                              "residual_rms_rad_s": float(np.sqrt(2 * best.cost / count.sum()))}
    for i, k in enumerate(FREE):
        v, sd, tv = x[i] * scale[i], sigma[i] * scale[i], getattr(truth, k)
        out[k] = {"truth": tv, "fitted": round(float(v), 6), "sigma": round(float(sd), 6),
                  "z": round(float((v - tv) / sd), 2)}
    return out


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("t1", nargs="?", type=float, default=0.35)
    ap.add_argument("--input", choices=("deconvolved", "measured", "true"), default="deconvolved")
    ap.add_argument("--phase-hub", type=float, default=0.0)
    ap.add_argument("--phase-flywheel", type=float, default=0.0)
    ap.add_argument("--input-noise", type=int, default=0, metavar="K",
                    help="add the flywheel sensor's noise to sigma, from K draws")
    ap.add_argument("--skip", type=float, default=0.0, metavar="S",
                    help="leave out the hub windows before S seconds")
    ap.add_argument("--bags", nargs="+", default=["truth_a", "truth_b", "truth_c"])
    a = ap.parse_args()
    for bag_name in a.bags:
        print(json.dumps(probe(bag_name, a.t1, a.input, a.phase_hub, a.phase_flywheel,
                                a.input_noise, a.skip)), flush=True)
