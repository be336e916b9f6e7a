"""Writing an analysis to a folder: the PNGs, metrics.json and the one-page report.html."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from .. import __version__
from ..models import frame as F
from ..models.fourdof import modes
from ..paper import TABLE2
from ..params import UNITS, DrivelineParams
from ..signals import FlywheelTrace
from ..signals.inputs import RPM
from ..signals.runup import HYSTERESIS_RPM, MIN_SPAN_RPM, campbell, crossings, segments
from ..signals.spectra import order_tracks, spectrogram
from ..study.vehicle.sweep4dof import CompareResult, SweepResult
from . import interactive as ia
from .analyze import ORDERS, SIGNALS, Analysis
from .html import esc, fmt, image, page, table
from .views import SpectrumView, colour_limits

METRIC_ROWS = (("theta01_dot_max_rpm", "max dtheta01 (rpm)"),
               ("theta01_dot_min_rpm", "min dtheta01 (rpm)"),
               ("theta01_dot_pp_rpm", "dtheta01 peak-to-peak (rpm)"),
               ("t_max_s", "t_max (s)"),
               ("rattle_23_pct", "rattle_23, headset pair (%)"),
               ("rattle_34_pct", "rattle_34, unloaded pair (%)"),
               ("loss_fraction_23", "contact-loss fraction 2-3"),
               ("loss_fraction_34", "contact-loss fraction 3-4"))


class Views:
    """What the report draws, derived from an Analysis and a SpectrumView: monotonic
    segments, mode crossings, Campbell matrices, colour limits (per unit)."""

    def __init__(self, a: Analysis, view: SpectrumView | None = None) -> None:
        self.view = view or SpectrumView()
        self.speed = a.orders[0].speed_rpm
        self.speed_t = a.orders[0].t
        self.segments = segments(self.speed)
        self.crossings = crossings(ORDERS, a.natural_hz, self.speed, self.segments)
        dth = a.spectra["dtheta01"]
        self.campbells = [c for d in ("up", "down")
                          if (c := campbell(dth, self.speed, self.segments, d)) is not None]
        self.clim = colour_limits(a.spectra.values(), self.view, a.window)
        self.fmax = self.view.top_hz(dth)

    def to_json(self) -> dict[str, Any]:
        return {
            "spectrogram_fmax_hz": self.fmax, "spectrogram_zoom_hz": self.view.zoom_hz,
            "spectrogram_clim_db": {u: list(c) for u, c in self.clim.items()},
            "spectrogram_clim_source": {
                u: "given" if u in self.view.clim or "" in self.view.clim else
                f"largest value shown, {self.view.db_range:g} dB below it" for u in self.clim},
            "segments": [{"direction": s.direction, "rpm": list(s.span(self.speed)),
                          "t_s": [float(self.speed_t[s.index[0]]), float(self.speed_t[s.index[-1]])]}
                         for s in self.segments],
            "mode_crossings": [{"order": c.order, "mode_hz": c.f_hz, "rpm": c.rpm,
                                "direction": c.direction} for c in self.crossings],
        }


def figures(a: Analysis, v: Views | None = None) -> dict[str, bytes]:
    """PNG name -> bytes, in report order (for slides)."""
    from .. import interrupt
    from . import plots  # matplotlib (~0.5 s): only where PNGs are drawn (not in `fleet`)

    v = v or Views(a)
    view = a.view
    out = {"time.png": plots.time_plots(view, a.params, a.window, a.metrics.t_max, a.envelope)}
    for key, label, unit in SIGNALS:
        interrupt.check()  # a few seconds of figures: stop between them on Ctrl-C
        out[f"spectrogram_{key}.png"] = plots.spectrogram_plot(
            a.spectra[key], label, v.speed, a.natural_hz, a.window, clim=v.clim[unit],
            bands=v.view.bands(a.spectra[key]))
    if v.campbells:
        out["campbell.png"] = plots.campbell_plot(v.campbells, a.natural_hz, ORDERS,
                                                  v.clim["rad/s"], v.fmax)
    out["orders.png"] = plots.order_plot(a.orders, a.natural_hz, v.segments, v.crossings)
    out["envelope.png"] = plots.envelope_plot(a.envelope, F.dtheta01(view), a.hilbert)
    return out


def write_analysis(a: Analysis, out: str | Path, view: SpectrumView | None = None,
                   progress: Callable[[], None] | None = None, pngs: bool = True,
                   plotlyjs: bool | str = True) -> list[Path]:
    """Write everything into ``out`` (created; files of the same names are replaced);
    ``progress()`` after the figures and after the page. ``pngs`` False: the page and
    metrics.json only (the PNGs cost most of the time); ``plotlyjs``: ``ia.Embedder``'s."""
    v = Views(a, view)
    figs = figures(a, v) if pngs else {}
    if progress is not None:
        progress()
    html = report_html(a, figs, v, plotlyjs)
    if progress is not None:
        progress()
    return _write(Path(out), {**figs, "metrics.json": _json(analysis_json(a, v)),
                              "report.html": html})


def analysis_json(a: Analysis, v: Views) -> dict[str, Any]:
    """metrics.json: the analysis and what the report drew (colour limits, segments)."""
    return {**a.to_json(), "report": v.to_json()}


def report_html(a: Analysis, figs: dict[str, bytes], v: Views | None = None,
                plotlyjs: bool | str = True) -> str:
    v = v or Views(a)
    embed = ia.Embedder(plotlyjs)  # plotly.js goes with the first figure: embed in page order
    env = a.envelope
    time_html = embed(ia.time_figure(a.view, a.params, a.metrics.t_max, env))
    j = a.to_json()
    m, run = j["metrics"], j["from_running_metric_topics"]
    exp, mod = TABLE2["experiment"], TABLE2["paper_model"]
    rows = [(label, m[k], run.get(k), exp.get(k), mod.get(k)) for k, label in METRIC_ROWS]
    tr = j["stage_transitions"]
    rows.append(("stage I/II transitions (drive + coast)", f"{tr['total']} ({tr['drive']} + "
                 f"{tr['coast']})", None, None, None))
    rows.append(("dtheta01 envelope max (rpm), at (s)",
                 f"{j['dtheta01_envelope_max_rpm']:.1f} at {j['dtheta01_envelope_t_max_s']:.3f}",
                 None, None, None))
    origin = ("a bare flywheel-speed bag: run through the 4DOF model here (parameters from "
              "--config, output filter none), the estimated bag kept in a temporary folder only"
              if a.estimated else "a driveline recording: the recorded states are analysed as "
              f"they are (output filter: {j['output_filter']})")
    stft = j["stft"]
    summary = (
        f"<p>Bag <code>{esc(a.bag)}</code>: {esc(origin)}.</p>"
        f"<p>Window {a.window[0]:.3f} - {a.window[1]:.3f} s ({esc(a.window_source)}), "
        f"{m['n_samples']} samples. Time axis: seconds from the whole second of the first "
        "output stamp (the model time of <code>estimate</code>).</p>"
        "<p class=\"note\">Figures: drag to zoom, double-click to reset, hover for values; "
        "the time histories share one time axis."
        + (" The same figures as PNG (for slides) lie beside this file: "
           + ", ".join(f"<code>{esc(n)}</code>" for n in figs) + "." if figs else "") + "</p>")
    win = (f"the metric topics at {run['window_end_s']:.3f} s, over their sliding window from "
           f"{run['window_start_s']:.3f} s" if "window_end_s" in run else
           "the metric topics (cumulative in this recording)")
    metrics = (table(("quantity", "this recording", "metric topics", "paper, experiment",
                      "paper, model"), rows)
               + f"<p class=\"note\">Eqs. (8)-(9) over the window on the recorded states; {win}. "
               "The metric topics hold the estimator's values on its instantaneous states: "
               "with a mean output filter the recorded states are averaged over each output "
               "interval and the peaks differ from them. The paper's input is not available, "
               "so its Table 2 values are for scale, not for matching.</p>")
    clim = "; ".join(f"dB re 1 {esc(u)}: {c[0]:.1f} to {c[1]:.1f}" for u, c in v.clim.items())
    specs = (f"<p class=\"note\">Hann window {stft['window_s'] * 1e3:.0f} ms ({stft['nperseg']} "
             f"samples), hop {stft['hop']} ({stft['overlap'] * 100:.1f} % overlap), FFT "
             f"{stft['nfft']} (bin {stft['bin_hz']:.2f} Hz, resolution {stft['resolution_hz']:.2f}"
             " Hz). Amplitude of a sinusoid, dB re 1 of the signal's unit. Colour scale, one per "
             f"unit over the whole report ({esc(j_clim_source(v))}): {clim}. Left: 0-"
             f"{v.view.zoom_hz:g} Hz (the clutch modes and orders 2-6), right: the band to "
             f"{v.fmax:g} Hz. Engine orders 2, 4, 6 from the flywheel speed; natural "
             "frequencies of the linearised 4DOF model (Table 1) for stages I and II_d. "
             "Options: --fmax, --db-range, --clim, --stft-window, --stft-overlap, "
             "--stft-zero-pad.</p>"
             + "".join(embed(ia.spectrogram_figure(
                 a.spectra[k], label, v.speed, a.natural_hz, a.window, ORDERS, v.clim[u],
                 v.view.bands(a.spectra[k]))) for k, label, u in SIGNALS))
    segs = ", ".join(f"run-{s.direction} {lo:.0f}-{hi:.0f} rpm" for s in v.segments
                     for lo, hi in [s.span(v.speed)]) or "none"
    campbell_html = (embed(ia.campbell_figure(v.campbells, a.natural_hz, ORDERS, v.clim["rad/s"],
                                              v.fmax)) if v.campbells else
                     f"<p>No run-up or run-down spanning {MIN_SPAN_RPM:g} rpm in the window.</p>")
    marks = "".join(f"<li>order {c.order:g} meets {c.f_hz:.1f} Hz at {c.rpm:.0f} rpm "
                    f"(run-{c.direction})</li>" for c in v.crossings)
    counts = a.input_counts or {}
    params = a.params.to_dict()
    other = {k: val for k, val in a.custom_data.items()
             if k not in ("powertrain_sim.params", "powertrain_sim.input_counts")}
    prov = (f"<p>Software version {esc(a.custom_data.get('powertrain_sim.version', 'not recorded'))}"
            f" (this report: {esc(__version__)}).</p>"
            + "<h3>Input counts</h3>"
            + (table(("count", "samples"), sorted(counts.items())) if counts else
               "<p>The bag records no input counts.</p>")
            + "<h3>Bag metadata (custom_data)</h3>" + table(("key", "value"), sorted(other.items()))
            + f"<details><summary>Parameter set ({len(params)} values, SI)</summary>"
            + table(("parameter", "value", "unit"), ((k, val, UNITS[k]) for k, val in params.items()))
            + "</details>")
    sections = [
        ("Recording", summary),
        ("Transient metrics and the paper's Table 2", metrics),
        ("Time histories", time_html),
        ("Spectrograms", specs),
        ("Campbell diagram of dtheta01", campbell_html
         + f"<p class=\"note\">Monotonic segments of the engine speed (trend reversals with "
         f"{HYSTERESIS_RPM:g} rpm hysteresis, segments under {MIN_SPAN_RPM:g} rpm left out): "
         f"{esc(segs)}. Each column is one STFT slice of dtheta01 at its window-mean engine "
         "speed (the slices where a segment's speed reaches a new extreme), sorted by speed; "
         "run-ups and run-downs apart. Same colour scale as the dtheta01 spectrogram.</p>"),
        ("Order tracks of dtheta01", embed(ia.order_figure(a.orders, v.segments, v.crossings))
         + "<p class=\"note\">One line per monotonic segment, so a run-up and the run-down "
         "after it are apart and cranking makes no loop. Largest STFT amplitude within one "
         "resolution bin of each order's frequency, per slice; empty where the order lies "
         "below two resolution bins or above Nyquist. Neighbouring orders are apart by 2 x "
         f"the rotation frequency, so below about {60 * stft['resolution_hz']:.0f} rpm their "
         "lines share a main lobe. Mode crossings:</p>"
         + (f"<ul class=\"note\">{marks}</ul>" if marks else "<p>none</p>")),
        ("Envelope of dtheta01", embed(ia.envelope_figure(env, F.dtheta01(a.view), a.hilbert))
         + f"<p class=\"note\">Peak-hold envelope: the largest |dtheta01| within "
         f"{env.hold_s * 1e3:.0f} ms (one period of the slowest clutch mode) centred on each "
         "sample, so it never exceeds the largest sample. The Hilbert envelope (dotted, for "
         "reference) assumes a narrow-band signal; dtheta01 is broadband here (stage impacts) "
         + (f"and its Hilbert envelope peaks at {a.hilbert.peak / RPM:.0f} rpm against a "
            f"largest sample of {env.peak / RPM:.0f} rpm.</p>" if a.hilbert else ".</p>")),
        ("Events and rattle episodes", events_html(j["events"])),
        ("Provenance", prov),
    ]
    return page("Start-up analysis: " + Path(a.bag).name, sections, __version__)


def j_clim_source(v: Views) -> str:
    auto = f"the largest value shown, {v.view.db_range:g} dB below it"
    if not v.view.clim:
        return auto
    return "given by --clim" + ("" if "" in v.view.clim else f" where named, else {auto}")


def events_html(events: list[dict]) -> str:
    """One table of the recording's start-ups, shut-downs and rattle episodes."""
    if not events:
        return "<p>No start-up, shut-down or rattle episode in this recording.</p>"
    rows = []
    for e in events:
        ep = e["kind"] == "rattle episode"
        what = f"rattle episode, pair {e['pair'][0]}-{e['pair'][1]}" if ep else e["kind"]
        end = e.get("t_event_s", e.get("t_end_s"))
        detail = (f"peak {e['peak_rattle_pct']:.1f} %, mean {e['mean_rattle_pct']:.1f} %, "
                  f"{e['speed_min_rpm']:.0f}-{e['speed_max_rpm']:.0f} rpm, dominant "
                  f"{e['dominant_order']}" if ep else
                  f"dtheta01 pp {e['theta01_dot_pp_rpm']:.0f} rpm, rattle {e['rattle_23_pct']:.1f} / "
                  f"{e['rattle_34_pct']:.1f} %")
        rows.append((what, f"{e['t_start_s']:.3f}", f"{end:.3f}", f"{end - e['t_start_s']:.3f}",
                     detail))
    return (table(("event", "start (s)", "end (s)", "duration (s)", "summary"), rows)
            + "<p class=\"note\">Rattle episodes: the windowed rattle of a pair above 30 % for "
            "at least 0.5 s, ended below 90 % of it (docs/model.md); one still open at the end "
            "of the recording ends there.</p>")


def _write(out: Path, files: dict[str, bytes | str]) -> list[Path]:
    out.mkdir(parents=True, exist_ok=True)
    for name, data in files.items():
        path = out / name
        path.write_bytes(data) if isinstance(data, bytes) else path.write_text(data, encoding="utf-8")
    return [out / n for n in files]


def write_sweep(res: SweepResult, out: str | Path) -> list[Path]:
    """sweep.png (Fig. 6), sweep.json and report.html (plot and table)."""
    from . import plots

    fig = plots.sweep_plot(res.param, np.array(res.factors), res.column("theta01_dot_pp") / RPM,
                           res.column("rattle_23"), res.correlation)
    j = res.to_json()
    keys = ("factor", "value", "theta01_dot_pp_rpm", "rattle_23_pct", "rattle_34_pct",
            "theta01_dot_max_rpm", "theta01_dot_min_rpm", "t_max_s")
    body = (image(fig, "sweep") + f"<p>Pearson correlation of dtheta01_pp and rattle_23 over "
            f"the cases: {fmt(j['correlation_pp_rattle_23'])}. Input {esc(res.input_name)}, "
            f"window {res.window[0]:g}-{res.window[1]:g} s, base {esc(res.param)} = "
            f"{res.base_value:g} {esc(UNITS[res.param])}.</p>"
            + table(keys, ([c[k] for k in keys] for c in j["cases"])))
    html = page(f"Sweep of {res.param}", [("Fig. 6 style", body)], __version__)
    return _write(Path(out), {"sweep.png": fig, "sweep.json": _json(j), "report.html": html})


def write_compare(res: CompareResult, params: DrivelineParams, trace: FlywheelTrace,
                  out: str | Path) -> list[Path]:
    """Overlaid dtheta01 and theta01, dtheta01 spectrograms of both models (Fig. 7 style),
    compare.json and report.html with the table of metric differences."""
    from . import plots

    sel = (res.t >= res.window[0]) & (res.t <= res.window[1])
    t = res.t[sel]
    files: dict[str, bytes | str] = {
        "compare_dtheta01.png": plots.overlay_plot(
            {k: v[sel] / RPM for k, v in res.dtheta01.items()}, t, "dtheta01 (rpm)",
            "Clutch relative speed: 4DOF and 2DOF (Eq. 10)"),
        "compare_theta01.png": plots.overlay_plot(
            {k: v[sel] * plots.DEG for k, v in res.theta01.items()}, t, "theta01 (deg)",
            "Clutch relative angle: 4DOF and 2DOF (Eq. 10)"),
    }
    natural = {s: modes(params, s).frequencies_hz for s in ("I", "II_d")}
    fs = 1.0 / float(np.median(np.diff(res.t)))
    specs = {m: spectrogram(x, fs, t0=float(res.t[0]), unit="rad/s") for m, x in res.dtheta01.items()}
    view = SpectrumView()
    clim = colour_limits(specs.values(), view, res.window)["rad/s"]  # both models on one scale
    for model, spec in specs.items():
        speed = order_tracks(spec, trace.t, trace.omega0, (2.0,))[0].speed_rpm
        files[f"spectrogram_dtheta01_{model}.png"] = plots.spectrogram_plot(
            spec, f"dtheta01, {model} model (natural frequencies: the 4DOF's)", speed, natural,
            res.window, clim=clim, bands=view.bands(spec))
    j = res.to_json()
    rows = [(k, j["4dof"][k], j["2dof"][k], d) for k, d in j["difference_2dof_minus_4dof"].items()]
    body = (table(("quantity", "4DOF", "2DOF", "2DOF - 4DOF"), rows)
            + f"<p>dtheta01 over the window: correlation {j['dtheta01_correlation']:.3f}, RMS "
            f"difference {j['dtheta01_rms_difference_rpm']:.1f} rpm. The 2DOF has no backlash: "
            "its rattle metrics are zero by construction.</p>"
            + "".join(image(v, k) for k, v in files.items() if isinstance(v, bytes)))
    files["compare.json"] = _json(j)
    files["report.html"] = page("4DOF against the reduced 2DOF model", [("Fig. 7 style", body)],
                                __version__)
    return _write(Path(out), files)


def _json(obj: object) -> str:
    return json.dumps(obj, indent=2, allow_nan=False) + "\n"
