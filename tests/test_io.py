"""Measurement files in and out (powertrain_sim.io): MDF4 files written by asammdf here,
CSV in its dialects, into input bags and back; estimate and analyze on a file directly;
export to Parquet, CSV and MDF4 read back (values, units, provenance)."""

from __future__ import annotations

import json
from pathlib import Path

import asammdf
import numpy as np
import pytest
from rosbags.typesys import Stores, get_typestore

from powertrain_sim import cli
from powertrain_sim.bag import BagWriter, Topic, bag_summary, open_bag, read_flywheel
from powertrain_sim.bag.cdr import JointStateLayout
from powertrain_sim.io import ChannelError, ImportOptions, export_bag, import_measurement
from powertrain_sim.io import csv as iocsv
from powertrain_sim.io import mdf as iomdf
from powertrain_sim.io import parquet as iopq
from powertrain_sim.io.export import EVENT_KEYS, bag_tables
from powertrain_sim.io.importer import HUB_JOINT, HUB_TOPIC
from powertrain_sim.offline import SYNTH_EPOCH_NS, estimate_bag, synth_bag
from powertrain_sim.params import DrivelineParams
from powertrain_sim.signals import startup_trace
from powertrain_sim.signals.inputs import RPM

from .conftest import ROOT

DEMO = ROOT / "bags" / "startup_demo"
START_NS = 1_780_000_000_123_456_789  # a header start time with all nine digits used


def write_mf4(path: Path, groups: list[list[tuple[str, str, np.ndarray, np.ndarray]]],
              start_ns: int = START_NS) -> Path:
    """An MDF4 file by asammdf: each group a list of (name, unit, t_s, values) on one master."""
    m = asammdf.MDF(version="4.10")
    m.header.abs_time = start_ns
    for g in groups:
        m.append([asammdf.Signal(v, t, name=n, unit=u) for n, u, t, v in g])
    m.save(path, overwrite=True)
    return path


def speeds(n: int, rate: float) -> tuple[np.ndarray, np.ndarray]:
    t = np.arange(n) / rate
    return t, 800.0 + 100.0 * np.sin(2 * np.pi * 3 * t)  # rpm


def bag_input(bag: Path, hub: bool = False) -> tuple[np.ndarray, np.ndarray]:
    src = read_flywheel(bag, HUB_TOPIC, HUB_JOINT) if hub else read_flywheel(bag)
    return src.stamps_ns, src.omega0


def one_error_line(capsys: pytest.CaptureFixture[str], argv: list[str]) -> str:
    assert cli.main(argv) == 2
    _, err = capsys.readouterr()
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("powertrain-sim: error: "), err
    return lines[0]


# --- MDF4 in ---------------------------------------------------------------------------

def test_mdf_one_group_rpm_with_hub(tmp_path: Path) -> None:
    t, w = speeds(500, 1000.0)
    f = write_mf4(tmp_path / "a.mf4", [[("EngineSpeed", "rpm", t, w), ("ClutchHubSpeed", "1/min", t, w - 5),
                                        ("EngineSpeedPosition", "deg", t, t)]])
    s = import_measurement(f, tmp_path / "bag")
    assert (s["flywheel_channel"], s["hub_channel"], s["flywheel_unit"]) == \
        ("EngineSpeed", "ClutchHubSpeed", "rpm")
    ns, omega = bag_input(tmp_path / "bag")
    np.testing.assert_array_equal(ns, START_NS + np.rint(t * 1e9).astype(np.int64))
    np.testing.assert_allclose(omega, w * RPM, rtol=1e-15)
    hns, hub = bag_input(tmp_path / "bag", hub=True)
    np.testing.assert_array_equal(hns, ns)
    np.testing.assert_allclose(hub, (w - 5) * RPM, rtol=1e-15)
    assert s["hub"] == "on the flywheel's time base already"


def test_mdf_two_rates_hub_resampled(tmp_path: Path) -> None:
    t, w = speeds(1000, 1000.0)
    th = np.arange(0, 200) / 200.0  # 200 Hz, ends at 0.995 s
    hub = 700.0 + 50.0 * th  # linear: interpolation is exact
    f = write_mf4(tmp_path / "b.mf4", [[("n_eng", "rpm", t, w)], [("clutch_hub_speed", "rpm", th, hub)]])
    s = import_measurement(f, tmp_path / "bag")
    hns, hv = bag_input(tmp_path / "bag", hub=True)
    assert s["hub"].startswith("resampled") and s["hub_samples"] == hns.size
    assert s["hub_uncovered"] == int(np.sum(t > th[-1] + 1e-12))  # past the hub's last sample
    tt = (hns - START_NS) * 1e-9
    np.testing.assert_allclose(hv, (700.0 + 50.0 * tt) * RPM, rtol=1e-12)


def test_mdf_name_in_two_groups_first_taken(tmp_path: Path) -> None:
    t, w = speeds(100, 1000.0)
    f = write_mf4(tmp_path / "dup.mf4", [[("EngineSpeed", "rpm", t, w)],
                                         [("EngineSpeed", "rpm", t[::2], w[::2] + 1)]])
    s = import_measurement(f, tmp_path / "bag")
    assert s["duplicate_names"] == ["EngineSpeed"] and s["samples"] == 100
    np.testing.assert_allclose(bag_input(tmp_path / "bag")[1], w * RPM)


def test_mdf_nan_gap_counted_and_left_out(tmp_path: Path) -> None:
    t, w = speeds(400, 1000.0)
    w[100:110] = np.nan
    w[300] = np.nan
    f = write_mf4(tmp_path / "g.mf4", [[("flywheel_speed", "rad/s", t, w)]])
    s = import_measurement(f, tmp_path / "bag")
    assert (s["nan_samples"], s["nan_gaps"]) == (11, 2)
    assert s["longest_gap_s"] == pytest.approx(0.011)  # sample 99 to sample 110
    ns, omega = bag_input(tmp_path / "bag")
    assert ns.size == 389 and np.isfinite(omega).all()
    np.testing.assert_array_equal(omega, w[np.isfinite(w)])  # rad/s: taken as it is


def test_mdf_channel_names_and_units(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    t, w = speeds(50, 100.0)
    f = write_mf4(tmp_path / "c.mf4", [[("Speed_A", "", t, w), ("Speed_B", "", t, w)]])
    line = one_error_line(capsys, ["import", str(f), "--out", str(tmp_path / "x")])
    assert "no flywheel speed channel" in line and "Speed_A, Speed_B" in line
    line = one_error_line(capsys, ["import", str(f), "--out", str(tmp_path / "x"),
                                   "--channel-flywheel", "Nope"])
    assert "no channel 'Nope'" in line and "channels: Speed_A, Speed_B" in line
    line = one_error_line(capsys, ["import", str(f), "--out", str(tmp_path / "x"),
                                   "--channel-flywheel", "speed_a"])
    assert "neither rpm nor rad/s" in line and "--units" in line
    assert not (tmp_path / "x").exists()
    assert cli.main(["import", str(f), "--out", str(tmp_path / "x"), "--channel-flywheel", "speed_a",
                     "--units", "rpm", "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["flywheel_channel"] == "Speed_A" and s["hub_channel"] is None
    np.testing.assert_allclose(bag_input(tmp_path / "x")[1], w * RPM)
    two = write_mf4(tmp_path / "d.mf4", [[("Flywheel_speed_left", "rpm", t, w),
                                          ("Flywheel_speed_right", "rpm", t, w)]])
    line = one_error_line(capsys, ["import", str(two), "--out", str(tmp_path / "y")])
    assert "several flywheel speed channels" in line and "--channel-flywheel" in line


def test_mdf_time_channel_absolute(tmp_path: Path) -> None:
    t, w = speeds(100, 100.0)
    abs_s = 1_790_000_000.0 + t  # a logger's own absolute time channel
    f = write_mf4(tmp_path / "t.mf4", [[("EngineSpeed", "rpm", t, w), ("unix_time", "s", t, abs_s)]])
    import_measurement(f, tmp_path / "bag", ImportOptions(time_channel="unix_time"))
    ns, _ = bag_input(tmp_path / "bag")
    assert ns[0] == 1_790_000_000 * 10**9
    np.testing.assert_allclose(np.diff(ns), 1e7, atol=500)  # float s: sub-us at this epoch


def test_not_an_mdf_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "bad.mf4"
    bad.write_bytes(b"not mdf at all" * 10)
    assert "not a readable MDF file" in one_error_line(capsys, ["import", str(bad), "--out",
                                                                str(tmp_path / "x")])


# --- CSV in ----------------------------------------------------------------------------

def test_csv_comma_rpm(tmp_path: Path) -> None:
    f = tmp_path / "a.csv"
    f.write_text("# logger v1\nt_s,omega0_rpm,clutch_hub_rpm\n0,600,590\n0.001,610,600\n0.002,nan,605\n"
                 "0.003,630,\n")
    s = import_measurement(f, tmp_path / "bag")
    ns, omega = bag_input(tmp_path / "bag")
    np.testing.assert_array_equal(ns, SYNTH_EPOCH_NS + np.array([0, 1, 3]) * 1_000_000)
    np.testing.assert_allclose(omega, np.array([600, 610, 630]) * RPM)
    assert s["nan_samples"] == 1 and s["start_source"].startswith("relative times")
    hns, hub = bag_input(tmp_path / "bag", hub=True)
    # hub resampled over its good samples (0..2 ms); 3 ms lies past its last good one
    np.testing.assert_array_equal(hns, ns[:2])
    np.testing.assert_allclose(hub, np.array([590, 600]) * RPM)


def test_csv_semicolon_decimal_comma_units_row(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    f = tmp_path / "b.csv"
    f.write_text("Zeit;Motordrehzahl;Temp\ns;rad/s;degC\n0,000;10,5;20\n0,002;11,25;20\n0,004;12;20\n")
    line = one_error_line(capsys, ["import", str(f), "--out", str(tmp_path / "x")])
    assert "no flywheel speed channel" in line and "channels: Motordrehzahl, Temp" in line
    s = import_measurement(f, tmp_path / "bag", ImportOptions(flywheel="Motordrehzahl", time_channel="Zeit"))
    assert s["flywheel_unit"] == "rad_s" and s["rate_hz"] == pytest.approx(500.0)
    ns, omega = bag_input(tmp_path / "bag")
    np.testing.assert_array_equal(ns - SYNTH_EPOCH_NS, [0, 2_000_000, 4_000_000])
    np.testing.assert_array_equal(omega, [10.5, 11.25, 12.0])


def test_csv_absolute_times(tmp_path: Path) -> None:
    f = tmp_path / "c.csv"
    f.write_text("time,engine_speed [rpm]\n1790000000.000000001,100\n1790000000.001000001,200\n"
                 "1790000000.002000001,300\n")
    s = import_measurement(f, tmp_path / "bag")
    ns, _ = bag_input(tmp_path / "bag")
    np.testing.assert_array_equal(ns, 1_790_000_000 * 10**9 + 1 + np.arange(3) * 1_000_000)  # exact
    assert s["flywheel_unit"] == "rpm" and s["start_source"].startswith("absolute")
    f2 = tmp_path / "d.csv"
    f2.write_text("timestamp,flywheel_rad_s\n2026-03-01T10:00:00Z,1\n2026-03-01T10:00:00.5Z,2\n")
    import_measurement(f2, tmp_path / "bag2")
    ns2, _ = bag_input(tmp_path / "bag2")
    assert ns2[1] - ns2[0] == 500_000_000 and ns2[0] == 1_772_359_200 * 10**9


def test_csv_latin1_and_hub_never_covered(tmp_path: Path) -> None:
    f = tmp_path / "w.csv"
    f.write_bytes("Zeit [s];Drehzahl Schwungrad [1/min];Temp [°C];n_in [1/min]\n0;800;20;\n0,01;810;20;\n"
                  .encode("cp1252"))
    s = import_measurement(f, tmp_path / "bag", ImportOptions(flywheel="Drehzahl Schwungrad [1/min]"))
    assert s["flywheel_unit"] == "rpm" and s["hub_channel"] == "n_in [1/min]" and s["hub_samples"] == 0
    with open_bag(tmp_path / "bag") as r:  # an all-NaN hub: no hub topic
        assert [c.topic for c in r.connections] == ["/flywheel/joint_states"]


def test_csv_bad_cells(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    f = tmp_path / "e.csv"
    f.write_text("when,omega0_rpm\n0,1\n0.1,2\n")
    line = one_error_line(capsys, ["import", str(f), "--out", str(tmp_path / "x")])
    assert "no time column" in line and "--time-channel" in line and "when, omega0_rpm" in line
    f.write_text("t_s,omega0_rpm\n0,1\n0.1,one\n0.2,3\n")
    assert "holds 'one', not a number" in one_error_line(capsys, ["import", str(f), "--out",
                                                                  str(tmp_path / "x")])
    f.write_text("t_s,omega0_rpm\n0,1\n0.1,2,3\n0.2,3\n")
    assert "data row 2 has 3 fields" in one_error_line(capsys, ["import", str(f), "--out",
                                                                str(tmp_path / "x")])


# --- round trips through the bag and estimate ------------------------------------------

@pytest.mark.parametrize("suffix", [".csv", ".mf4"])
def test_bundled_input_round_trip(tmp_path: Path, suffix: str) -> None:
    """The bundled bag's input exported and imported back: the same stamps and speeds."""
    out = tmp_path / f"in{suffix}"
    export_bag(DEMO, out, ["/flywheel/joint_states"], as_wide=True)
    import_measurement(out, tmp_path / "back")
    ns0, w0 = bag_input(DEMO)
    ns1, w1 = bag_input(tmp_path / "back")
    np.testing.assert_array_equal(ns1, ns0)
    np.testing.assert_array_equal(w1, w0)


@pytest.fixture(scope="module")
def short_bags(tmp_path_factory: pytest.TempPathFactory, params: DrivelineParams) -> tuple[Path, Path]:
    """A 2 s start-up (one event) as a flywheel bag, and its estimate."""
    d = tmp_path_factory.mktemp("io")
    synth_bag(startup_trace(duration_s=2.0), d / "in")
    res = estimate_bag(d / "in", d / "est", params)
    assert res.error is None
    return d / "in", d / "est"


def _output_messages(bag: Path) -> dict[str, list[bytes]]:
    with open_bag(bag) as r:
        out: dict[str, list[bytes]] = {}
        for c, _, data in r.messages():
            out.setdefault(c.topic, []).append(bytes(data))
    return out


def test_estimate_on_mdf_equals_estimate_on_bag(tmp_path: Path, short_bags: tuple[Path, Path],
                                                capsys: pytest.CaptureFixture[str]) -> None:
    bag, est = short_bags
    mf4 = tmp_path / "run.mf4"
    assert cli.main(["export", str(bag), "--out", str(mf4)]) == 0
    capsys.readouterr()
    assert cli.main(["estimate", str(mf4), "--out", str(tmp_path / "est"), "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["input_bag"] == str(mf4) and s["samples"] == 2001
    assert _output_messages(tmp_path / "est") == _output_messages(est)


def test_analyze_on_csv(tmp_path: Path, short_bags: tuple[Path, Path],
                        capsys: pytest.CaptureFixture[str]) -> None:
    bag, _ = short_bags
    f = tmp_path / "run.csv"
    assert cli.main(["export", str(bag), "--out", str(f), "--wide"]) == 0
    capsys.readouterr()
    assert cli.main(["analyze", str(f), "--out", str(tmp_path / "rep"), "--json", "--no-png"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["bag"] == str(f) and out["ran_model"] and out["window_source"] == "start-up event"
    assert (tmp_path / "rep" / "report.html").is_file()


# --- export ----------------------------------------------------------------------------

def _read_back(out: Path, fmt: str, wide: bool) -> tuple[dict[str, object], dict[str, str]]:
    if fmt == "mf4":
        tabs, meta, _ = iomdf.read_tables(out)
        return dict(tabs), meta
    reader = iopq.read_table if fmt == "parquet" else iocsv.read_table
    files = [out] if wide else sorted(out.iterdir())
    got = [reader(f) for f in files]
    return {t.topic: t for t, _ in got}, got[0][1]


@pytest.mark.parametrize("fmt", ["parquet", "csv", "mf4"])
@pytest.mark.parametrize("wide", [False, True])
def test_export_round_trip(tmp_path: Path, short_bags: tuple[Path, Path], fmt: str, wide: bool) -> None:
    _, est = short_bags
    out = tmp_path / f"run.{fmt}"
    summary = export_bag(est, out, as_wide=wide)
    tables, meta, _ = bag_tables(est)
    if wide:
        from powertrain_sim.io.export import wide as widen

        tables = [widen(tables)]
    back, got_meta = _read_back(out, fmt, wide)
    assert set(back) == {t.topic for t in tables} == set(summary["tables"])
    for tab in tables:
        b = back[tab.topic]
        np.testing.assert_array_equal(b.stamps_ns, tab.stamps_ns)
        assert [(c.name, c.unit) for c in b.columns] == [(c.name, c.unit) for c in tab.columns]
        for c, d in zip(tab.columns, b.columns, strict=True):
            np.testing.assert_array_equal(d.values, c.values)
    for k in ("powertrain_sim.version", "powertrain_sim.params", "powertrain_sim.input_counts"):
        assert got_meta[k] == meta[k]
    assert json.loads(got_meta["powertrain_sim.params"])["K_I"] > 0
    if not wide:
        ev = back["/driveline/events"]
        assert ev.stamps_ns.size == 1  # the start-up of the 2 s trace, detected
        pp = next(c for c in ev.columns if c.name == "theta01_dot_pp")
        assert pp.unit == "rad/s" and 100 * RPM < pp.values[0] < 1000 * RPM


def test_export_labels_and_choices(tmp_path: Path, short_bags: tuple[Path, Path],
                                   capsys: pytest.CaptureFixture[str]) -> None:
    _, est = short_bags
    s = export_bag(est, tmp_path / "c.parquet", ["driveline/clutch", "/driveline/metrics/rattle_23"])
    assert s["tables"] == {"/driveline/clutch": {"rows": 2001, "columns": ["theta01_rad", "dtheta01_rad_s",
                                                                          "T01_N_m"]},
                           "/driveline/metrics/rattle_23": {"rows": 2001, "columns": ["rattle_23_pct"]}}
    line = one_error_line(capsys, ["export", str(est), "--out", str(tmp_path / "x.csv"), "--topics", "/nope"])
    assert "--topics /nope: not in the bag" in line and "/driveline/clutch" in line
    line = one_error_line(capsys, ["export", str(est), "--out", str(tmp_path / "x.xlsx")])
    assert ".parquet, .csv or .mf4" in line
    line = one_error_line(capsys, ["export", str(est), "--out", str(tmp_path / "c.parquet")])
    assert "exists" in line and "--force" in line
    with pytest.raises(ChannelError):
        export_bag(est, tmp_path / "w.csv", ["/driveline/events"], as_wide=True)


def test_export_recorded_events_and_hub(tmp_path: Path, short_bags: tuple[Path, Path]) -> None:
    """A recording with the node's events topic (DiagnosticStatus, values as text, rpm) and a
    measured hub: events as recorded, in SI; the hub in the wide table."""
    _, est = short_bags
    ts = get_typestore(Stores.ROS2_JAZZY)
    status, kv = ts.types["diagnostic_msgs/msg/DiagnosticStatus"], ts.types["diagnostic_msgs/msg/KeyValue"]
    values = dict.fromkeys(EVENT_KEYS, "1") | {"theta01_dot_pp_rpm": "284.5", "t_end_s": "1.5"}
    ev = status(level=0, name="n: start-up", message="start-up event", hardware_id="driveline",
                values=[kv(key=k, value=v) for k, v in values.items()])
    raw = bytes(ts.serialize_cdr(ev, "diagnostic_msgs/msg/DiagnosticStatus"))
    msgs = _output_messages(est)
    with open_bag(est) as r:
        conns = {c.topic: c.msgtype for c in r.connections}
        logs: dict[str, list[int]] = {}
        for c, log, _ in r.messages():
            logs.setdefault(c.topic, []).append(log)
    custom = bag_summary(est)["custom_data"]
    hub_ns = np.array(logs["/flywheel/joint_states"][::2], dtype=np.int64)  # at half the rate
    lay = JointStateLayout.build((HUB_JOINT,))
    hub = lay.encode(hub_ns, np.zeros((hub_ns.size, 1)), np.full((hub_ns.size, 1), 42.0),
                     np.zeros((hub_ns.size, 1)))
    topics = [Topic(t, ty) for t, ty in conns.items()]
    topics += [Topic("/driveline/events", "diagnostic_msgs/msg/DiagnosticStatus"),
               Topic(HUB_TOPIC, "sensor_msgs/msg/JointState")]
    rec = tmp_path / "rec"
    with BagWriter(rec, topics, custom_data=custom) as w:
        for t in conns:
            w.write_many([t], np.array(logs[t], dtype=np.int64), msgs[t])
        w.write_many(["/driveline/events"], np.array([logs[t][-1] + 1]), [raw])
        w.write_many([HUB_TOPIC], hub_ns, hub)
    s = export_bag(rec, tmp_path / "e.parquet")
    assert s["events"] == "as recorded"
    ev_tab, _ = iopq.read_table(tmp_path / "e.parquet" / "driveline_events.parquet")
    pp = next(c for c in ev_tab.columns if c.name == "theta01_dot_pp")
    assert pp.unit == "rad/s" and pp.values[0] == pytest.approx(284.5 * RPM)
    export_bag(rec, tmp_path / "w.parquet", as_wide=True)
    wide_tab, _ = iopq.read_table(tmp_path / "w.parquet")
    h = next(c for c in wide_tab.columns if c.name == "omega1_measured")
    assert h.unit == "rad/s"
    inside = wide_tab.stamps_ns <= hub_ns[-1]
    np.testing.assert_array_equal(h.values[inside], 42.0)  # interpolated between the samples
    assert np.isnan(h.values[~inside]).all()  # never extrapolated
