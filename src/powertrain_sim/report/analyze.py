"""Analysis of a recording: the numbers behind the paper's Figs. 3-5 and Table 2 (no plotting).

A driveline recording (``estimate`` output or a node recording) is read back as frames;
a bare flywheel-speed bag is first run through the model by ``offline.estimate_bag`` into
a temporary bag (with ``output_filter`` none, so that the analysed states are the
instantaneous ones the metrics are defined on), then read the same way: one code path.

Window: ``window`` if given, else the first detected start-up event (rest -> above 600 rpm,
1.5 s, ``signals.events``), else the whole recording. Metrics (Eqs. 8-9) are computed
over the window on the recorded states; the running-metric topics, which the estimator
computes on the instantaneous states, give an independent value of the rattle metrics
over the window (and of dtheta01_pp for a window that starts at the first sample).
"""

from __future__ import annotations

import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..bag import bag_summary
from ..models import frame as F
from ..models.fourdof import modes
from ..outputs import DrivelineRecording, has_driveline, read_driveline
from ..paper import TABLE2
from ..params import DrivelineParams, params_from_mapping
from ..signals.envelope import Envelope, hilbert_envelope, peak_hold_envelope
from ..signals.episodes import detect_episodes
from ..signals.events import ShutdownDetector, StartupDetector
from ..signals.inputs import RPM
from ..signals.metrics import TransientMetrics, records_of, transient_metrics
from ..signals.orders import OrderTracker, clutch_band_hz
from ..signals.spectra import (
    OrderTrack,
    Spectrogram,
    StftSettings,
    band_track,
    order_tracks,
    spectrogram,
)
from ..signals.window import WindowedMetrics

ORDERS = (2.0, 4.0, 6.0)
#: The spectrogram signals: key, label, unit (dB re 1 of the unit).
SIGNALS = (("d2theta0", "flywheel acceleration d2theta0", "rad/s^2"),
           ("dtheta01", "clutch relative speed dtheta01", "rad/s"),
           ("ddelta23", "headset mesh relative speed ddelta23", "m/s"),
           ("ddelta34", "unloaded mesh relative speed ddelta34", "m/s"))


@dataclass(frozen=True)
class Analysis:
    """Everything the report shows; arrays on the recording's time axis (s)."""

    bag: str
    estimated: bool  # True: a bare flywheel bag, run through the model here
    params: DrivelineParams
    frames: np.ndarray
    window: tuple[float, float]
    window_source: str
    metrics: TransientMetrics
    transitions: dict[str, int]
    from_running: dict[str, float]
    spectra: dict[str, Spectrogram]
    orders: tuple[OrderTrack, ...]
    envelope: Envelope
    natural_hz: dict[str, tuple[float, ...]]
    custom_data: dict[str, str]
    input_counts: dict[str, int] | None
    hilbert: Envelope | None = None  # the Hilbert envelope, for reference (it overshoots)
    #: the clutch-mode band (Hz) and its track over the spectrogram's slices (rad/s)
    clutch_band_hz: float = float("nan")
    clutch_band: np.ndarray | None = None
    #: every event of the whole recording: start-ups, shut-downs, rattle episodes (to_json
    #: with "kind"), in time order
    events: tuple[dict[str, Any], ...] = ()

    @property
    def view(self) -> np.ndarray:
        """The frames inside the window."""
        t = self.frames[:, F.T]
        return self.frames[(t >= self.window[0]) & (t <= self.window[1])]

    def to_json(self) -> dict[str, Any]:
        """metrics.json: the window's metrics next to Table 2, and how they were obtained."""
        m = self.metrics.to_json()
        return {
            "bag": self.bag, "ran_model": self.estimated, "window_s": list(self.window),
            "window_source": self.window_source, "metrics": m,
            "stage_transitions": self.transitions,
            "from_running_metric_topics": self.from_running,
            "dtheta01_envelope_max_rpm": self.envelope.peak / RPM,
            "dtheta01_envelope_t_max_s": self.envelope.t_peak,
            "dtheta01_envelope_method": self.envelope.method,
            "dtheta01_envelope_hold_s": self.envelope.hold_s,
            "dtheta01_hilbert_envelope_max_rpm": (self.hilbert.peak / RPM if self.hilbert
                                                  else None),
            "paper_table2": TABLE2,
            "natural_frequencies_hz": {k: list(v) for k, v in self.natural_hz.items()},
            "stft": next(iter(self.spectra.values())).describe(),
            "software_version": self.custom_data.get("powertrain_sim.version"),
            "output_filter": self.custom_data.get("powertrain_sim.output_filter", "unknown"),
            "input_counts": self.input_counts,
            "events": list(self.events),
        }


def load_recording(bag: str | Path, params: DrivelineParams,
                   keep: Path | None = None) -> tuple[DrivelineRecording, bool]:
    """The driveline frames of a bag; a bare flywheel bag is run through the model first
    (into ``keep``, a new bag directory, where given; else a temporary one)."""
    from ..offline import estimate_bag

    if has_driveline(bag):
        return read_driveline(bag), False
    if keep is not None:
        res = estimate_bag(bag, keep, params, average=False)
        if res.error:
            raise OSError(res.error)
        return read_driveline(keep), True
    with tempfile.TemporaryDirectory(prefix="ptsim-analyze-") as tmp:
        res = estimate_bag(bag, Path(tmp) / "estimated", params, average=False)
        if res.error:
            raise OSError(res.error)
        return read_driveline(Path(tmp) / "estimated"), True


def analyze(bag: str | Path, params: DrivelineParams, window: tuple[float, float] | None = None,
            stft: StftSettings | None = None, rattle_warn_pct: float = 30.0,
            episode_min_s: float = 0.5, keep: Path | None = None) -> Analysis:
    """Analyse a recording; ``params`` are used where the bag does not record its own;
    ``keep``: where to keep the model run of a bare flywheel bag (``load_recording``)."""
    rec, estimated = load_recording(bag, params, keep)
    custom = dict(rec.custom_data)
    if estimated:  # keep the bare bag's own provenance next to that of the model run
        custom.update({f"input bag: {k}": v for k, v in bag_summary(bag)["custom_data"].items()})
    if rec.params is not None:
        params = params_from_mapping(rec.params, f"{bag}: recorded parameters")
    fr = rec.frames
    source = "argument"
    if window is None:
        events = StartupDetector(params.b).update(fr)
        if events:
            window, source = (events[0].t_start, events[0].t_end), "start-up event"
        else:
            window, source = (float(fr[0, F.T]), float(fr[-1, F.T])), "whole recording"
    metrics = transient_metrics(fr, params.b, window)
    t, sig = _uniform(fr, window, (stft or StftSettings()).window_s, params)
    fs = 1.0 / (t[1] - t[0])
    spectra = {k: spectrogram(sig[k], fs, stft, t0=t[0], unit=u) for k, _, u in SIGNALS}
    inside = (fr[:, F.T] >= window[0]) & (fr[:, F.T] <= window[1])
    natural = {s: modes(params, s).frequencies_hz for s in ("I", "II_d")}
    f_band = clutch_band_hz(params)
    return Analysis(
        str(bag), estimated, params, fr, (float(window[0]), float(window[1])), source, metrics,
        stage_transitions(fr[inside, F.THETA01], params.phi_I_c, params.phi_I_d),
        _from_running(rec, inside, params.b), spectra,
        order_tracks(spectra["dtheta01"], t, sig["omega0"], ORDERS),
        _peak_hold(fr, window, 1.0 / min(natural["I"])),
        natural, custom, rec.input_counts, _envelope(fr, window),
        f_band, band_track(spectra["dtheta01"], f_band),
        recording_events(rec, params, stft, rattle_warn_pct, episode_min_s),
    )


def recording_events(rec: DrivelineRecording, params: DrivelineParams,
                     stft: StftSettings | None = None, rattle_warn_pct: float = 30.0,
                     episode_min_s: float = 0.5) -> tuple[dict[str, Any], ...]:
    """Start-ups, shut-downs and rattle episodes over the whole recording, as the node
    reports them: the windowed rattle from the recorded metric topics where they match the
    frames (else over the frames, each one sample, with the recording's window), the
    dominant order from the live tracker over the recorded dtheta01."""
    fr = rec.frames
    events: list[dict[str, Any]] = []
    for det in (StartupDetector(params.b), ShutdownDetector(params.b)):
        events += [{"kind": e.kind, **e.to_json()} for e in det.update(fr)]
    n = fr.shape[0]
    r23, r34 = rec.running.get("rattle_23"), rec.running.get("rattle_34")
    if r23 is not None and r34 is not None and r23[1].size == n == r34[1].size:
        rattle = (r23[1], r34[1])
    else:
        w = float(rec.custom_data.get("powertrain_sim.metrics_window_s", 1.5))
        out = WindowedMetrics(params.b, w).update(fr, records_of(fr, params.b))
        rattle = (out[:, 1], out[:, 2])
    cols = []
    if n > 16:
        cols = OrderTracker(clutch_band_hz(params), stft).update(
            fr[:, F.T], F.dtheta01(fr), fr[:, F.OMEGA0])
    episodes = detect_episodes(fr[:, F.T], *rattle, fr[:, F.OMEGA0], cols, rattle_warn_pct,
                               episode_min_s)
    events += [{"kind": "rattle episode", **e.to_json()} for e in episodes]
    events.sort(key=lambda e: e.get("t_start_s", 0.0))
    return tuple(events)


def _uniform(fr: np.ndarray, window: tuple[float, float], pad: float,
             p: DrivelineParams) -> tuple[np.ndarray, dict]:
    """The STFT signals over the window plus half an STFT window each side, on a uniform
    grid at the median sample rate (interpolated where samples are missing)."""
    t = fr[:, F.T]
    sel = (t >= window[0] - pad / 2) & (t <= window[1] + pad / 2)
    fr, t = fr[sel], t[sel]
    if t.size < 3:
        raise ValueError(f"window {window[0]:g}-{window[1]:g} s holds fewer than 3 samples")
    dt = float(np.median(np.diff(t)))
    grid = t[0] + dt * np.arange(round((t[-1] - t[0]) / dt) + 1)
    omega0 = np.interp(grid, t, fr[:, F.OMEGA0])
    d23 = p.r_hi * fr[:, F.OMEGA2] + p.r_ho * fr[:, F.OMEGA3]  # mesh kinematics, Eqs. (6)-(7)
    d34 = p.r_ui * fr[:, F.OMEGA3] + p.r_uo * fr[:, F.OMEGA4]
    return grid, {
        "omega0": omega0,
        "d2theta0": np.gradient(omega0, grid),
        "dtheta01": np.interp(grid, t, F.dtheta01(fr)),
        "ddelta23": np.interp(grid, t, d23),
        "ddelta34": np.interp(grid, t, d34),
    }


def _peak_hold(fr: np.ndarray, window: tuple[float, float], hold_s: float) -> Envelope:
    """Peak-hold envelope of dtheta01 over the window (``signals.envelope``: one period of
    the slowest clutch mode)."""
    t = fr[:, F.T]
    sel = (t >= window[0]) & (t <= window[1])
    return peak_hold_envelope(t[sel], F.dtheta01(fr[sel]), hold_s)


def _envelope(fr: np.ndarray, window: tuple[float, float], pad: float = 0.25) -> Envelope:
    """Hilbert envelope of dtheta01, computed with ``pad`` s more each side where the
    recording has it (the transform's end effects fall outside), then cut to the window."""
    t = fr[:, F.T]
    sel = (t >= window[0] - pad) & (t <= window[1] + pad)
    env = hilbert_envelope(t[sel], F.dtheta01(fr[sel]))
    keep = (env.t >= window[0]) & (env.t <= window[1])
    i = int(np.argmax(np.where(keep, env.envelope, -np.inf)))
    return Envelope(env.t[keep], env.envelope[keep], float(env.t[i]), float(env.envelope[i]))


def stage_transitions(theta01: np.ndarray, phi_I_c: float, phi_I_d: float) -> dict[str, int]:
    """Crossings of the stage I/II boundaries theta01 = +phi_I_d (drive), -phi_I_c (coast)."""
    drive = int(np.count_nonzero(np.diff(np.sign(theta01 - phi_I_d)) != 0))
    coast = int(np.count_nonzero(np.diff(np.sign(theta01 + phi_I_c)) != 0))
    return {"drive": drive, "coast": coast, "total": drive + coast}


def _from_running(rec: DrivelineRecording, inside: np.ndarray, b: float) -> dict[str, float]:
    """The metric topics' values for the window. A recording that names its
    ``metrics_window_s`` holds sliding-window values: those of the window's last row, over
    (its time - metrics_window_s, its time] (``window_start_s``, ``window_end_s``), the
    estimator's values at every integrator substep end (docs/model.md). Older recordings
    hold cumulative values: see ``_from_cumulative``."""
    width = rec.custom_data.get("powertrain_sim.metrics_window_s")
    if width is None:
        return _from_cumulative(rec, inside, b)
    idx = np.flatnonzero(inside)
    n = rec.frames.shape[0]
    out: dict[str, float] = {}
    if idx.size == 0:
        return out
    i1 = int(idx[-1])
    for key, name, scale in (("rattle_23", "rattle_23_pct", 1.0), ("rattle_34", "rattle_34_pct", 1.0),
                             ("theta01_dot_pp", "theta01_dot_pp_rpm", 1.0 / RPM)):
        if key in rec.running and rec.running[key][1].size == n:
            out[name] = float(rec.running[key][1][i1] * scale)
    if out:
        t1 = float(rec.frames[i1, F.T])
        out["window_start_s"], out["window_end_s"] = t1 - float(width), t1
    return out


def _from_cumulative(rec: DrivelineRecording, inside: np.ndarray, b: float) -> dict[str, float]:
    """Window metrics recovered from cumulative running topics (recordings made before the
    metrics were windowed).

    Running rattle r_i after row i encodes the sum of squared departures over the N_i
    substep ends so far, S_i = (r_i b / 100)^2 N_i (Eqs. 8-9), so a window's rattle is that
    of S differences. N_i counts 1 for the first row and, for every later one, the
    substeps the kernel took over its interval, ceil(interval / DEFAULT_H_MAX / 1.001) (as the
    kernel cuts it, with the estimator's default substep): exact for ``estimate`` at the
    input rate; off for a recording made with another h_max, across a gap that
    re-initialised the model, or where an interval is within the stamps' rounding (1 ns) of
    a whole number of substeps.
    """
    from ..integrate import DEFAULT_H_MAX
    from ..integrate.kernel import STAMP_SLACK

    idx = np.flatnonzero(inside)
    n = rec.frames.shape[0]
    out: dict[str, float] = {}
    if idx.size == 0:
        return out
    i0, i1 = int(idx[0]), int(idx[-1])
    per_row = np.ones(n)
    intervals = np.diff(rec.frames[:, F.T])
    per_row[1:] = np.maximum(1.0, np.ceil(intervals / DEFAULT_H_MAX * (1.0 - STAMP_SLACK)))
    counts = np.cumsum(per_row)
    for key in ("rattle_23", "rattle_34"):
        if key in rec.running and rec.running[key][1].size == n and b > 0:
            s = (rec.running[key][1] * b / 100.0) ** 2 * counts
            total = s[i1] - (s[i0 - 1] if i0 else 0.0)
            cnt = counts[i1] - (counts[i0 - 1] if i0 else 0.0)
            out[f"{key}_pct"] = float(np.sqrt(max(total, 0.0) / cnt) / b * 100.0)
    pp = rec.running.get("theta01_dot_pp")
    if i0 == 0 and pp is not None and pp[1].size == n:
        out["theta01_dot_pp_rpm"] = float(pp[1][i1] / RPM)
    return out
