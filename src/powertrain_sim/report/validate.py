"""Validation of the model against a recording with a measured clutch-hub speed.

The bag's flywheel speed drives the model (``offline.estimate_bag`` into a temporary bag,
instantaneous states, as ``analyze`` does; a bag that already holds the estimator's outputs
and residuals is read as it is). Measured dtheta01 is the flywheel speed minus the
measured hub speed, at the hub's stamps (the flywheel speed linearly interpolated there);
the model's is omega0 - omega1 at its frames. Over the start-up window (the first
start-up event on the model's frames, else the whole recording): the paper's Table 2
quantities of both, with the errors model - measured; a truth bag's true states
(``truth/...``) are shown beside them. Then the residual (measured minus estimated hub
speed, ``driveline/residuals``) in time, its spectrogram, and the engine-order amplitudes
of dtheta01, measured against the model's (``signals.spectra.order_tracks``).
"""

from __future__ import annotations

import json
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .. import __version__
from ..bag import BagError, read_flywheel, read_hub
from ..models import frame as F
from ..models.fourdof import modes
from ..outputs import DrivelineRecording, has_driveline, read_driveline, read_residuals
from ..params import DrivelineParams
from ..signals.events import StartupDetector
from ..signals.inputs import RPM
from ..signals.residuals import Residuals
from ..signals.spectra import OrderTrack, Spectrogram, order_tracks, spectrogram

ORDERS = (2.0, 4.0, 6.0)
TABLE2_KEYS = ("theta01_dot_max_rpm", "theta01_dot_min_rpm", "theta01_dot_pp_rpm", "t_max_s")


def table2(t: np.ndarray, dtheta01: np.ndarray, window: tuple[float, float]) -> dict[str, float]:
    """max, min, pp of dtheta01 (rpm) and the time of the largest |dtheta01| (s) over the window."""
    sel = (t >= window[0]) & (t <= window[1])
    if not sel.any():
        raise ValueError(f"window {window[0]:g}-{window[1]:g} s holds no sample")
    x, ts = dtheta01[sel], t[sel]
    return {"theta01_dot_max_rpm": float(x.max() / RPM), "theta01_dot_min_rpm": float(x.min() / RPM),
            "theta01_dot_pp_rpm": float((x.max() - x.min()) / RPM),
            "t_max_s": float(ts[int(np.argmax(np.abs(x)))])}


@dataclass(frozen=True)
class Validation:
    bag: str
    window: tuple[float, float]
    window_source: str
    t: np.ndarray  # the measured samples' times (s, the model's axis)
    measured_dtheta01: np.ndarray  # rad/s
    model_t: np.ndarray
    model_dtheta01: np.ndarray
    residuals: Residuals
    residual_t: np.ndarray
    tables: dict[str, dict[str, float]]  # measured, model, truth (if any)
    errors: dict[str, float]  # model - measured
    residual_spectrum: Spectrogram | None
    residual_speed_rpm: np.ndarray  # the engine speed at the spectrum's slices (rpm)
    natural_hz: dict[str, tuple[float, ...]]  # the model's, stages I and II drive
    orders_measured: tuple[OrderTrack, ...]
    orders_model: tuple[OrderTrack, ...]

    def to_json(self) -> dict[str, Any]:
        r = self.residuals.residual
        inside = (self.residual_t >= self.window[0]) & (self.residual_t <= self.window[1])
        return {
            "bag": self.bag, "window_s": list(self.window), "window_source": self.window_source,
            "table2": self.tables, "error_model_minus_measured": self.errors,
            "residual": {"samples": int(r.size),
                         "rms_rad_s": float(np.sqrt(np.mean(r ** 2))) if r.size else None,
                         "rms_in_window_rad_s": float(np.sqrt(np.mean(r[inside] ** 2)))
                         if inside.any() else None,
                         "window_rms_max_rad_s": float(self.residuals.rms.max()) if r.size else None},
            "order_amplitude_max_rpm": {
                f"{tr.order:g}": {"measured": _nanmax(tr.amplitude / RPM),
                                  "model": _nanmax(tm.amplitude / RPM)}
                for tr, tm in zip(self.orders_measured, self.orders_model, strict=True)},
        }


def _nanmax(a: np.ndarray) -> float | None:
    return float(np.nanmax(a)) if np.isfinite(a).any() else None


def _model(bag: Path, params: DrivelineParams) -> tuple[DrivelineRecording, Residuals | None]:
    from ..offline import estimate_bag

    if has_driveline(bag):
        return read_driveline(bag), read_residuals(bag)
    with tempfile.TemporaryDirectory(prefix="ptsim-validate-") as tmp:
        out = Path(tmp) / "estimated"
        res = estimate_bag(bag, out, params, average=False)
        if res.error:
            raise OSError(res.error)
        return read_driveline(out), read_residuals(out)


def validate(bag: str | Path, params: DrivelineParams) -> Validation:
    """Validate ``params`` on a bag with a measured hub speed (BagError where it has none)."""
    bag = Path(bag)
    hub = read_hub(bag)
    if hub is None:
        raise BagError(f"{bag}: no measured clutch-hub speed (/clutch_hub/joint_states): "
                       "nothing to validate against")
    fly = read_flywheel(bag)
    rec, residuals = _model(bag, params)
    fr = rec.frames
    events = StartupDetector(params.b).update(fr)
    if events:
        window, source = (events[0].t_start, events[0].t_end), "start-up event"
    else:
        window, source = (float(fr[0, F.T]), float(fr[-1, F.T])), "whole recording"
    fo = np.argsort(fly.stamps_ns, kind="stable")
    ho = np.argsort(hub.stamps_ns, kind="stable")
    t_fly = (fly.stamps_ns[fo] - rec.t0_ns) * 1e-9
    t = (hub.stamps_ns[ho] - rec.t0_ns) * 1e-9
    keep = (t >= t_fly[0]) & (t <= t_fly[-1]) & np.isfinite(hub.omega0[ho])
    t = t[keep]
    w0 = np.interp(t, t_fly, fly.omega0[fo])
    meas = w0 - hub.omega0[ho][keep]
    tm, model = fr[:, F.T], F.dtheta01(fr)
    tables = {"measured": table2(t, meas, window), "model": table2(tm, model, window)}
    if has_driveline(bag, prefix="truth/"):
        truth = read_driveline(bag, prefix="truth/")
        tt = (truth.frames[:, F.T] + (truth.t0_ns - rec.t0_ns) * 1e-9)
        tables["truth"] = table2(tt, F.dtheta01(truth.frames), window)
    errors = {k: tables["model"][k] - tables["measured"][k] for k in TABLE2_KEYS}
    res = residuals or Residuals()
    rt = (res.stamps_ns - rec.t0_ns) * 1e-9
    spec = None
    speed_rpm = np.empty(0)
    orders_m: tuple[OrderTrack, ...] = ()
    orders_e: tuple[OrderTrack, ...] = ()
    dt = float(np.median(np.diff(t))) if t.size > 2 else 0.0
    if dt > 0:
        grid = t[0] + dt * np.arange(round((t[-1] - t[0]) / dt) + 1)
        speed = np.interp(grid, t_fly, fly.omega0[fo])
        try:
            sm = spectrogram(np.interp(grid, t, meas), 1 / dt, t0=grid[0], unit="rad/s")
            se = spectrogram(np.interp(grid, tm, model), 1 / dt, t0=grid[0], unit="rad/s")
            orders_m = order_tracks(sm, grid, speed, ORDERS)
            orders_e = order_tracks(se, grid, speed, ORDERS)
            if res.size > 2:
                spec = spectrogram(np.interp(grid, rt, res.residual), 1 / dt, t0=grid[0],
                                   unit="rad/s")
                speed_rpm = order_tracks(spec, grid, speed, (2.0,))[0].speed_rpm
        except ValueError:  # shorter than an STFT window: spectra left out
            pass
    return Validation(str(bag), (float(window[0]), float(window[1])), source, t, meas, tm, model,
                      res, rt, tables, errors, spec, speed_rpm,
                      {s: modes(params, s).frequencies_hz for s in ("I", "II_d")}, orders_m, orders_e)


def write_validation(v: Validation, out: str | Path) -> list[Path]:
    """validate.json, the figures (PNG) and report.html (Table 2, residual, spectra, orders)."""
    from . import plots
    from .html import image, page, table

    files: dict[str, bytes | str] = {}
    sel = (v.t >= v.window[0]) & (v.t <= v.window[1])
    selm = (v.model_t >= v.window[0]) & (v.model_t <= v.window[1])
    files["dtheta01_measured_model.png"] = _overlay(
        {"measured": (v.t[sel], v.measured_dtheta01[sel] / RPM),
         "model": (v.model_t[selm], v.model_dtheta01[selm] / RPM)},
        "dtheta01 (rpm)", "Clutch relative speed, measured (flywheel - hub) and model")
    if v.residuals.size:
        files["residual.png"] = _overlay(
            {"residual": (v.residual_t, v.residuals.residual),
             "windowed rms": (v.residual_t, v.residuals.rms)},
            "rad/s", "Hub speed residual, measured - estimated")
    if v.residual_spectrum is not None:
        files["residual_spectrogram.png"] = plots.spectrogram_plot(
            v.residual_spectrum, "Hub speed residual (measured - estimated)", v.residual_speed_rpm,
            v.natural_hz, v.window)
    if v.orders_measured:
        files["orders.png"] = _overlay(
            {f"order {tr.order:g} {name}": (tr.t, tr.amplitude / RPM)
             for name, tracks in (("measured", v.orders_measured), ("model", v.orders_model))
             for tr in tracks}, "amplitude (rpm)",
            "dtheta01 engine orders, measured (solid) and model (dashed)",
            styles=[{"color": f"C{i}", "ls": ls} for ls in ("-", "--")
                    for i in range(len(v.orders_measured))])
    j = v.to_json()
    cols = [c for c in ("measured", "model", "truth") if c in v.tables]
    rows = [(k, *(v.tables[c][k] for c in cols), v.errors[k]) for k in TABLE2_KEYS]
    body = (f"<p>Window {v.window[0]:.3f}-{v.window[1]:.3f} s ({v.window_source}). Measured "
            "dtheta01 = flywheel minus measured hub speed.</p>"
            + table(("quantity", *cols, "model - measured"), rows))
    r = j["residual"]
    rbody = (f"<p>{r['samples']} residuals, rms {r['rms_rad_s']} rad/s, largest windowed rms "
             f"{r['window_rms_max_rad_s']} rad/s.</p>")
    sections = [("Table 2, measured and model", body),
                ("Residual", rbody + "".join(image(d, k) for k, d in files.items()
                                             if isinstance(d, bytes)))]
    files["validate.json"] = json.dumps(j, indent=2, allow_nan=False) + "\n"
    files["report.html"] = page(f"Validation on {Path(v.bag).name}", sections, __version__)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    for name, data in files.items():
        path = out / name
        path.write_bytes(data) if isinstance(data, bytes) else path.write_text(data, encoding="utf-8")
    return [out / n for n in files]


def _overlay(series: dict[str, tuple[np.ndarray, np.ndarray]], ylabel: str, title: str,
             styles: list[dict[str, Any]] | None = None) -> bytes:
    from . import plots  # first: it selects the Agg backend

    fig, ax = plots.plt.subplots(figsize=plots.SIZE, layout="constrained")
    for i, (name, (x, y)) in enumerate(series.items()):
        ax.plot(x, y, lw=0.8, label=name, **(styles[i] if styles else {}))
    ax.set_xlabel("time (s)")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize="small")
    return plots.png(fig)
