"""Writing an analysis to a folder: the PNGs, metrics.json and the one-page report.html."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .. import __version__
from ..models import frame as F
from ..models.fourdof import modes
from ..paper import TABLE2
from ..params import UNITS, DrivelineParams
from ..signals import FlywheelTrace
from ..signals.inputs import RPM
from ..signals.spectra import order_tracks, spectrogram
from ..study.vehicle.sweep4dof import CompareResult, SweepResult
from . import plots
from .analyze import SIGNALS, Analysis
from .html import esc, fmt, image, page, table

METRIC_ROWS = (("theta01_dot_max_rpm", "max dtheta01 (rpm)"),
               ("theta01_dot_min_rpm", "min dtheta01 (rpm)"),
               ("theta01_dot_pp_rpm", "dtheta01 peak-to-peak (rpm)"),
               ("t_max_s", "t_max (s)"),
               ("rattle_23_pct", "rattle_23, headset pair (%)"),
               ("rattle_34_pct", "rattle_34, unloaded pair (%)"),
               ("loss_fraction_23", "contact-loss fraction 2-3"),
               ("loss_fraction_34", "contact-loss fraction 3-4"))


def figures(a: Analysis) -> dict[str, bytes]:
    """PNG name -> bytes, in report order."""
    view = a.view
    out = {"time.png": plots.time_plots(view, a.params, a.window, a.metrics.t_max)}
    for key, label, _ in SIGNALS:
        out[f"spectrogram_{key}.png"] = plots.spectrogram_plot(
            a.spectra[key], label, a.orders[0].speed_rpm, a.natural_hz, a.window)
    out["orders.png"] = plots.order_plot(a.orders, a.natural_hz)
    out["envelope.png"] = plots.envelope_plot(a.envelope, F.dtheta01(view))
    return out


def write_analysis(a: Analysis, out: str | Path) -> list[Path]:
    """Write everything into ``out`` (created; files of the same names are replaced)."""
    figs = figures(a)
    return _write(Path(out), {**figs, "metrics.json": _json(a.to_json()),
                              "report.html": report_html(a, figs)})


def report_html(a: Analysis, figs: dict[str, bytes]) -> str:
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
        "output stamp (the model time of <code>estimate</code>).</p>")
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
    specs = (f"<p class=\"note\">Hann window {stft['window_s'] * 1e3:.0f} ms ({stft['nperseg']} "
             f"samples), hop {stft['hop']} ({stft['overlap'] * 100:.1f} % overlap), FFT "
             f"{stft['nfft']} (bin {stft['bin_hz']:.2f} Hz, resolution {stft['resolution_hz']:.2f}"
             " Hz). Amplitude of a sinusoid, dB re 1 of the signal's unit; colour scale: the top "
             f"{plots.DB_RANGE:g} dB. Engine orders 2, 4, 6 from the flywheel speed; natural "
             "frequencies of the linearised 4DOF model (Table 1) for stages I and II_d below "
             "the Nyquist frequency. Override with --stft-window, --stft-overlap, "
             "--stft-zero-pad.</p>"
             + "".join(image(figs[f"spectrogram_{k}.png"], label) for k, label, _ in SIGNALS))
    counts = a.input_counts or {}
    params = a.params.to_dict()
    other = {k: v for k, v in a.custom_data.items()
             if k not in ("powertrain_sim.params", "powertrain_sim.input_counts")}
    prov = (f"<p>Software version {esc(a.custom_data.get('powertrain_sim.version', 'not recorded'))}"
            f" (this report: {esc(__version__)}).</p>"
            + "<h3>Input counts</h3>"
            + (table(("count", "samples"), sorted(counts.items())) if counts else
               "<p>The bag records no input counts.</p>")
            + "<h3>Bag metadata (custom_data)</h3>" + table(("key", "value"), sorted(other.items()))
            + f"<details><summary>Parameter set ({len(params)} values, SI)</summary>"
            + table(("parameter", "value", "unit"), ((k, v, UNITS[k]) for k, v in params.items()))
            + "</details>")
    sections = [
        ("Recording", summary),
        ("Transient metrics and the paper's Table 2", metrics),
        ("Time histories", image(figs["time.png"], "time histories")
         + "<p class=\"note\">Dashed: stage I/II boundaries; dotted: the stopper (stage II/III); "
         "shaded: the backlash band; purple: t_max.</p>"),
        ("Spectrograms", specs),
        ("Order tracks of dtheta01", image(figs["orders.png"], "order tracks")
         + "<p class=\"note\">Largest STFT amplitude within one resolution bin of each order's "
         "frequency, per slice; empty where the order lies below two resolution bins or above "
         "Nyquist. Neighbouring orders are apart by 2 x the rotation frequency, so below about "
         f"{60 * stft['resolution_hz']:.0f} rpm their lines share a main lobe.</p>"),
        ("Envelope of dtheta01", image(figs["envelope.png"], "envelope")
         + "<p class=\"note\">Magnitude of the analytic signal (scipy.signal.hilbert) of "
         "dtheta01 over the window. dtheta01 is not narrow-band here (stage impacts), so the "
         "envelope can lie above the largest sample.</p>"),
        ("Events and rattle episodes", events_html(j["events"])),
        ("Provenance", prov),
    ]
    return page("Start-up analysis: " + Path(a.bag).name, sections, __version__)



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
    for model, x in res.dtheta01.items():
        spec = spectrogram(x, fs, t0=float(res.t[0]), unit="rad/s")
        speed = order_tracks(spec, trace.t, trace.omega0, (2.0,))[0].speed_rpm
        files[f"spectrogram_dtheta01_{model}.png"] = plots.spectrogram_plot(
            spec, f"dtheta01, {model} model (natural frequencies: the 4DOF's)", speed, natural,
            res.window)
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
