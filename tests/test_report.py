"""The report an NVH engineer works in: spectrogram views and colour limits, Campbell
diagram, monotonic run-up/run-down segments, the envelope bound, a self-contained
report.html whose interactive figures render in a browser with no network."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from powertrain_sim.models import frame as F
from powertrain_sim.offline import estimate_bag, synth_bag
from powertrain_sim.report import interactive as ia
from powertrain_sim.report.analyze import ORDERS, analyze
from powertrain_sim.report.views import SpectrumView, colour_limits
from powertrain_sim.report.write import Views, write_analysis
from powertrain_sim.signals import startup_trace
from powertrain_sim.signals.envelope import hilbert_envelope, peak_hold_envelope
from powertrain_sim.signals.inputs import RPM
from powertrain_sim.signals.runup import HYSTERESIS_RPM, campbell, crossings, segments
from powertrain_sim.signals.spectra import spectrogram

from .conftest import one_error_line

ROOT = Path(__file__).resolve().parents[1]
STARTUP = ROOT / "bags" / "startup_demo"


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory, params) -> dict[str, Path]:
    tmp = tmp_path_factory.mktemp("report")
    synth_bag(startup_trace(duration_s=3.0), tmp / "bare")  # run-up, flare, run-down to idle
    estimate_bag(tmp / "bare", tmp / "rec", params, average=False)
    return {"rec": tmp / "rec", "tmp": tmp}


@pytest.fixture(scope="module")
def whole(recorded, params):
    return analyze(recorded["rec"], params, window=(0.0, 3.0))


# --- segments ---------------------------------------------------------------------------

def test_segments_split_at_the_reversal_and_never_loop() -> None:
    """Cranking plateau with a ripple inside the hysteresis, run-up, run-down: two
    segments, split at the top, each strictly monotonic (no loop at cranking)."""
    t = np.linspace(0.0, 3.0, 301)
    rpm = np.where(t < 0.5, 250.0 + 0.8 * HYSTERESIS_RPM / 2 * np.sin(2 * np.pi * 8 * t),
                   np.interp(t, [0.5, 1.2, 3.0], [250.0, 1600.0, 750.0]))
    segs = segments(rpm)
    assert [s.direction for s in segs] == ["up", "down"]
    up, down = segs
    top = int(np.argmax(rpm))
    assert up.index[-1] == top == down.index[0]
    assert np.all(np.diff(rpm[up.index]) > 0) and np.all(np.diff(rpm[down.index]) < 0)
    assert up.index[0] < np.searchsorted(t, 0.5)  # the cranking plateau belongs to the run-up
    # a reversal beyond the hysteresis is one
    wobble = np.concatenate([np.linspace(300, 1000, 50), np.linspace(1000, 800, 20),
                             np.linspace(800, 1500, 50)])
    assert [s.direction for s in segments(wobble)] == ["up", "down", "up"]
    assert segments(np.full(50, 750.0)) == []  # steady idle: no run-up


def test_campbell_matrix_axes() -> None:
    fs = 1000.0
    t = np.arange(0, 4.0, 1 / fs)
    rpm = np.interp(t, [0, 2, 4], [600, 3000, 600])
    phase = np.cumsum(2 * np.pi * 2 * rpm / 60 / fs)
    spec = spectrogram(np.sin(phase), fs)
    speed = np.interp(spec.t, t, rpm)
    segs = segments(speed)
    up = campbell(spec, speed, segs, "up")
    down = campbell(spec, speed, segs, "down")
    assert up is not None and down is not None
    assert up.amplitude.shape == (spec.f.size, up.speed_rpm.size)
    np.testing.assert_array_equal(up.f, spec.f)
    assert np.all(np.diff(up.speed_rpm) > 0) and np.all(np.diff(down.speed_rpm) > 0)
    lo, hi = segs[0].span(speed)
    assert up.speed_rpm[0] == lo and up.speed_rpm[-1] == hi
    assert up.edges_rpm().size == up.speed_rpm.size + 1
    # the order-2 line: each column's peak at 2 n / 60 Hz (within a bin)
    mid = (up.speed_rpm > 1000) & (up.speed_rpm < 2600)
    peak = up.f[np.argmax(up.amplitude[:, mid], axis=0)]
    assert np.abs(peak - 2 * up.speed_rpm[mid] / 60).max() <= 2 * (spec.f[1] - spec.f[0])
    assert campbell(spec, speed, [s for s in segs if s.direction == "up"], "down") is None
    marks = crossings((2.0,), {"I": (50.0,)}, speed, segs)
    assert [(c.rpm, c.direction) for c in marks] == [(1500.0, "up"), (1500.0, "down")]


# --- the envelope -------------------------------------------------------------------------

def test_peak_hold_envelope_bounds() -> None:
    t = np.arange(0, 1, 1e-3)
    x = np.sign(np.sin(2 * np.pi * 10 * t)) * np.exp(-3 * t)  # broadband: a square wave
    env = peak_hold_envelope(t, x, 0.1)
    assert env.peak == np.abs(x).max() and env.envelope.max() == env.peak
    assert np.all(env.envelope >= np.abs(x))
    assert hilbert_envelope(t, x).peak > 1.1 * np.abs(x).max()  # why not Hilbert
    with pytest.raises(ValueError):
        peak_hold_envelope(t, x, 0.0)


def test_envelope_of_the_bundled_startup_within_its_peak(params) -> None:
    """The bundled start-up (bare bag, through the model): the report's envelope of dtheta01
    exceeds the largest |sample| by no more than the stated margin, 0 (it is bounded by
    construction); the Hilbert envelope it replaces overshoots by more than 20 %."""
    a = analyze(STARTUP, params)
    peak = float(np.abs(F.dtheta01(a.view)).max())
    assert a.envelope.method == "peak-hold"
    assert a.envelope.envelope.max() <= peak * (1 + 0.0) + 1e-12
    assert a.envelope.peak == pytest.approx(peak, rel=1e-12)
    assert np.all(a.envelope.envelope >= np.abs(F.dtheta01(a.view)) - 1e-12)
    assert a.hilbert is not None and a.hilbert.peak > 1.2 * peak
    assert a.to_json()["dtheta01_envelope_max_rpm"] == pytest.approx(peak / RPM)


# --- views: fmax, dB range, colour limits -----------------------------------------------------

def test_fmax_limits_the_frequency_axis(whole) -> None:
    v = Views(whole, SpectrumView(fmax=150.0))
    assert v.fmax == 150.0
    spec = whole.spectra["dtheta01"]
    assert v.view.bands(spec) == [("0-150 Hz", 150.0)]  # below the zoom: one view
    fig = ia.spectrogram_figure(spec, "x", v.speed, whole.natural_hz, whole.window, ORDERS,
                                v.clim["rad/s"], v.view.bands(spec))
    df = spec.f[1] - spec.f[0]
    assert max(np.max(h.y) for h in fig.data if h.type == "heatmap") <= 150.0 + df
    assert list(fig.layout.yaxis.range) == [0, 150.0]
    full = Views(whole)
    assert [b for _, b in full.view.bands(spec)] == [200.0, float(spec.f[-1])]
    cb = ia.campbell_figure(v.campbells, whole.natural_hz, ORDERS, v.clim["rad/s"], v.fmax)
    assert max(np.max(h.y) for h in cb.data if h.type == "heatmap") <= 150.0 + df
    # the colour scale's top is the largest value shown (below fmax), per unit
    hi = float(spec.db()[spec.f <= 150.0][:, (spec.t >= 0) & (spec.t <= 3)].max())
    assert v.clim["rad/s"][1] == pytest.approx(hi)
    assert v.clim["rad/s"][0] == pytest.approx(hi - 60.0)


def test_colour_scale_shared_per_unit_and_db_range(whole) -> None:
    lim = colour_limits(whole.spectra.values(), SpectrumView(db_range=40.0), whole.window)
    assert set(lim) == {"rad/s^2", "rad/s", "m/s"}  # ddelta23 and ddelta34 share m/s
    top = max(float(whole.spectra[k].db().max()) for k in ("ddelta23", "ddelta34"))
    assert lim["m/s"] == pytest.approx((top - 40.0, top), abs=1e-9)
    for lo, hi in lim.values():
        assert hi - lo == pytest.approx(40.0)


def test_given_clim_is_used_in_both_reports(recorded, whole, params) -> None:
    """Two reports (two windows of one recording) with --clim: the same colour limits in
    both, in metrics.json and in the figures' colour axes; a unit's own limits win."""
    other = analyze(recorded["rec"], params)  # the detected start-up window
    view = SpectrumView(clim={"": (-50.0, 10.0), "m/s": (-90.0, -30.0)})
    seen = []
    for n, a in enumerate((whole, other)):
        out = recorded["tmp"] / f"clim{n}"
        write_analysis(a, out, view, pngs=False)  # the colour axes checked: the page's
        m = json.loads((out / "metrics.json").read_text())["report"]
        seen.append(m["spectrogram_clim_db"])
        html = (out / "report.html").read_text()
        assert '"cmin":-50.0,"cmax":10.0' in html.replace(" ", "")
        assert '"cmin":-90.0,"cmax":-30.0' in html.replace(" ", "")
    assert seen[0] == seen[1] == {"rad/s^2": [-50.0, 10.0], "rad/s": [-50.0, 10.0],
                                  "m/s": [-90.0, -30.0]}
    with pytest.raises(ValueError, match="LOW must be below HIGH"):
        SpectrumView(clim={"": (10.0, -50.0)})


def test_run_up_and_run_down_in_the_report(whole) -> None:
    """The 3 s start-up runs up to the flare and down to idle: both Campbell panels, and
    order tracks per segment."""
    v = Views(whole)
    assert [s.direction for s in v.segments] == ["up", "down"]
    assert [c.direction for c in v.campbells] == ["up", "down"]
    for s in v.segments:
        d = np.diff(v.speed[s.index])
        assert np.all(d > 0) if s.direction == "up" else np.all(d < 0)
    assert any(c.order == 2.0 and c.direction == "up" for c in v.crossings)
    fig = ia.order_figure(whole.orders, v.segments, v.crossings)
    assert len(fig.data) == len(ORDERS) * len(v.segments)


# --- report.html -----------------------------------------------------------------------------

@pytest.fixture(scope="module")
def report(recorded, whole) -> Path:
    out = recorded["tmp"] / "html"
    write_analysis(whole, out)
    return out / "report.html"


def test_report_html_is_self_contained(report) -> None:
    html = report.read_text()
    tags = re.findall(r"<script\b[^>]*>", html)
    assert tags and not [t for t in tags if "src" in t]  # every script inline
    # outside the scripts (plotly.js holds attribution links as strings), no reference out
    page = re.sub(r"<script\b[^>]*>.*?</script>", "", html, flags=re.S)
    assert not re.search(r"""(?:src|href)\s*=\s*["']?(?:https?:)?//""", page)
    assert not re.search(r"<link\b|@import|url\(", page)
    assert html.count("window.PlotlyConfig") == 1  # plotly.js inline, once
    assert html.count('class="plotly-graph-div"') == 8  # time, 4 spectrograms, Campbell, ...
    assert "dtheta01 (rpm)" in html and "peak-hold envelope" in html
    for png in ("time.png", "campbell.png", "orders.png", "spectrogram_dtheta01.png"):
        assert (report.parent / png).read_bytes()[:4] == b"\x89PNG"


CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")


@pytest.mark.skipif(CHROMIUM is None, reason="needs chromium (apt-get install chromium)")
def test_report_renders_offline_in_chromium(report, tmp_path: Path) -> None:
    """Headless Chromium with the network cut (a dead proxy, no host resolves): every
    plotly figure renders (its div gets plotly's SVG layers), from the file alone."""
    cmd = [CHROMIUM, "--headless=new", "--no-sandbox", "--disable-gpu", "--no-first-run",
           f"--user-data-dir={tmp_path / 'profile'}", "--proxy-server=127.0.0.1:9",
           "--host-resolver-rules=MAP * ~NOTFOUND", "--virtual-time-budget=20000",
           "--window-size=1400,2400", "--dump-dom", report.as_uri()]
    dom = subprocess.run(cmd, capture_output=True, text=True, timeout=300).stdout
    divs = re.findall(r'<div id="[^"]+" class="plotly-graph-div js-plotly-plot".*?<svg class="main-svg"',
                      dom, flags=re.S)
    assert len(divs) == 8, dom[:2000]
    assert dom.count('class="heatmaplayer"') + dom.count("heatmaplayer") >= 6  # drawn heatmaps


def test_cli_options(recorded, capsys: pytest.CaptureFixture[str]) -> None:
    from powertrain_sim import cli

    argv = ["analyze", str(recorded["rec"]), "--out", str(recorded["tmp"] / "cli"), "--force",
            "--json"]
    assert cli.main([*argv, "--fmax", "120", "--db-range", "45", "--clim", "-40", "20",
                     "rad/s"]) == 0
    r = json.loads(capsys.readouterr().out)["report"]
    assert r["spectrogram_fmax_hz"] == 120.0 and r["spectrogram_clim_db"]["rad/s"] == [-40.0, 20.0]
    lo, hi = r["spectrogram_clim_db"]["m/s"]
    assert hi - lo == pytest.approx(45.0)
    for bad in (("--clim", "5", "1"), ("--clim", "1", "2", "Nm"), ("--clim", "1"),
                ("--fmax", "0"), ("--db-range", "-3"), ("--clim", "a", "2")):
        one_error_line(capsys, [*argv, *bad])
