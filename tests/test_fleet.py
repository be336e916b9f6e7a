"""fleet: bags through analyze on Dask; the table, resuming, the rows against analyze, a
multi-process cluster of `dask scheduler` + `dask worker` on localhost."""

from __future__ import annotations

import json
import os
import shutil
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pa = pytest.importorskip("pyarrow")
pytest.importorskip("distributed")
import pyarrow.parquet as pq  # noqa: E402

from powertrain_sim.bag import SENSOR_DATA, BagWriter, Topic  # noqa: E402
from powertrain_sim.offline import SYNTH_EPOCH_NS, synth_bag  # noqa: E402
from powertrain_sim.signals import shutdown_trace, startup_trace  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
ENV = {**os.environ, "PYTHONPATH": str(ROOT / "src") + os.pathsep + os.environ.get("PYTHONPATH", "")}
DURATION = 2.0
TIMEOUT = 900  # generous: a loaded machine; nothing here asserts a duration


def run(*args: str, timeout: float = TIMEOUT) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "powertrain_sim", *args], capture_output=True,
                          text=True, timeout=timeout, env=ENV)


def _no_flywheel_bag(out: Path) -> None:
    """A valid bag whose only topic is no flywheel input (std_msgs/String)."""
    payload = bytes([0, 1, 0, 0, 3, 0, 0, 0]) + b"hi\0"
    ns = SYNTH_EPOCH_NS + np.arange(3, dtype=np.int64) * 1_000_000
    with BagWriter(out, [Topic("/log", "std_msgs/msg/String", SENSOR_DATA)]) as w:
        w.write_many(["/log"], ns, [payload] * 3)


@pytest.fixture(scope="module")
def fleet(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """Five bags (two good, truncated, no flywheel topic, not a bag) and one fleet run."""
    tmp = tmp_path_factory.mktemp("fleet")
    bags = tmp / "bags"
    synth_bag(startup_trace(duration_s=DURATION), bags / "veh1_20260102_good")
    synth_bag(shutdown_trace(duration_s=DURATION), bags / "veh2_20260103_down")
    shutil.copytree(bags / "veh1_20260102_good", bags / "veh1_20260104_trunc")
    mcap = next((bags / "veh1_20260104_trunc").glob("*.mcap"))
    mcap.write_bytes(mcap.read_bytes()[:20000])  # a recorder killed half-way
    _no_flywheel_bag(bags / "veh2_20260105_other")
    (bags / "veh3_20260106_junk").mkdir()
    (bags / "veh3_20260106_junk" / "notes.txt").write_text("not a bag\n")
    out = tmp / "out"
    proc = run("fleet", str(bags / "*"), "--out", str(out), "--workers", "2", "--json",
               "--vehicle-from", r"(?P<vehicle>veh\d+)_(?P<date>\d{8})")
    assert proc.returncode == 0, proc.stderr
    return {"tmp": tmp, "bags": bags, "out": out, "summary": json.loads(proc.stdout)}


def test_beside_another_cluster_stderr_stays_clean(fleet) -> None:
    """A second fleet (or any Dask cluster) on the machine holds 8787, the scheduler's
    default HTTP port: nothing is said about it (it was a warning of four lines)."""
    held = socket.socket()
    try:
        held.bind(("", 8787))
        held.listen()
    except OSError:  # something holds it already: the same situation
        pass
    try:
        proc = run("fleet", str(fleet["bags"] / "veh1_20260102_good"), "--out",
                   str(fleet["tmp"] / "beside"), "--workers", "1")
    finally:
        held.close()
    assert proc.returncode == 0, proc.stderr
    assert "in use" not in proc.stderr and "Warning" not in proc.stderr, proc.stderr


def _rows(out: Path) -> list[dict]:
    return pq.read_table(out / "fleet.parquet").to_pylist()


def test_rows_statuses_errors(fleet) -> None:
    s = fleet["summary"]
    assert (s["bags"], s["ok"], s["failed"], s["reused"]) == (5, 2, 3, 0)
    rows = _rows(fleet["out"])
    bag = {r["bag"]: r for r in rows if r["row"] == "bag"}
    assert set(bag) == {p.name for p in fleet["bags"].iterdir()}
    assert {k for k, r in bag.items() if r["status"] == "ok"} == {"veh1_20260102_good",
                                                                   "veh2_20260103_down"}
    assert "not finalised" in bag["veh1_20260104_trunc"]["error"]
    assert "no single flywheel topic" in bag["veh2_20260105_other"]["error"]
    assert "not a rosbag2 bag" in bag["veh3_20260106_junk"]["error"]
    for r in bag.values():  # one line each, no traceback
        assert r["status"] == "ok" or ("\n" not in r["error"] and "Traceback" not in r["error"])
    assert bag["veh1_20260102_good"]["vehicle"] == "veh1"
    assert bag["veh1_20260102_good"]["date"] == "2026-01-02"
    events = [(r["bag"], r["row"]) for r in rows if r["row"] != "bag"]
    # start-ups and shut-downs, and the rattle episodes analyze finds (issue 13)
    assert [e for e in events if e[1] != "rattle episode"] == [
        ("veh1_20260102_good", "start-up"), ("veh2_20260103_down", "shut-down")]
    assert {b for b, kind in events if kind == "rattle episode"} <= {"veh1_20260102_good",
                                                                      "veh2_20260103_down"}
    good = bag["veh1_20260102_good"]
    assert good["input_accepted"] == int(DURATION * 1000) + 1 and good["input_rejected"] == 0
    assert good["ran_model"] and len(good["param_hash"]) == 16 and len(good["bag_hash"]) == 32
    # the CSV holds the same rows; the page names every failed bag and links the reports
    assert len((fleet["out"] / "fleet.csv").read_text().strip().splitlines()) == len(rows) + 1
    html = (fleet["out"] / "fleet.html").read_text()
    assert all(b in html for b, r in bag.items() if r["status"] == "failed")
    assert 'href="bags/veh1_20260102_good/report.html"' in html
    assert (fleet["out"] / good["report"]).is_file()


@pytest.mark.parametrize("name", ["veh1_20260102_good", "veh2_20260103_down"])
def test_row_equals_analyze_json(fleet, name: str) -> None:
    proc = run("analyze", str(fleet["bags"] / name), "--out", str(fleet["tmp"] / f"a_{name}"),
               "--json", "--no-png")  # as fleet: the same page and metrics, no PNGs
    assert proc.returncode == 0, proc.stderr
    j = json.loads(proc.stdout)
    row = next(r for r in _rows(fleet["out"]) if r["bag"] == name and r["row"] == "bag")
    for k, v in j["metrics"].items():
        assert row[k] == v, k  # the same code path: equal, not close
    assert [row["t_start_s"], row["t_end_s"]] == j["window_s"]
    assert row["window_source"] == j["window_source"]
    assert row["stage_transitions"] == j["stage_transitions"]["total"]
    assert row["dtheta01_envelope_max_rpm"] == j["dtheta01_envelope_max_rpm"]
    assert {k: row[f"input_{k}"] for k in j["input_counts"]} == j["input_counts"]
    saved = json.loads((fleet["out"] / "bags" / name / "metrics.json").read_text())
    assert saved["metrics"] == j["metrics"]


def test_resume_skips_then_force_redoes(fleet) -> None:
    out = fleet["out"]
    results = sorted((out / "bags").glob("*/result.json"))
    stamps = [p.stat().st_mtime_ns for p in results]
    before = _rows(out)
    proc = run("fleet", str(fleet["bags"] / "*"), "--out", str(out), "--workers", "1", "--json",
               "--vehicle-from", r"(?P<vehicle>veh\d+)_(?P<date>\d{8})")
    assert proc.returncode == 0, proc.stderr
    s = json.loads(proc.stdout)
    assert (s["reused"], s["ok"], s["failed"]) == (5, 2, 3)
    assert [p.stat().st_mtime_ns for p in results] == stamps
    assert _rows(out) == before
    proc = run("fleet", str(fleet["bags"] / "veh1_20260102_good"), "--out", str(out),
               "--workers", "1", "--json", "--force", "--keep-bags")
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["reused"] == 0
    assert (out / "bags" / "veh1_20260102_good" / "result.json").stat().st_mtime_ns > stamps[0]
    row = next(r for r in _rows(out) if r["bag"] == "veh1_20260102_good")
    assert row["kept_bag"] == "bags/veh1_20260102_good/estimated"
    assert "/driveline/joint_states" in (out / row["kept_bag"] / "metadata.yaml").read_text()


def test_refuses_a_folder_that_is_not_a_fleets(fleet, tmp_path: Path) -> None:
    (tmp_path / "mine.txt").write_text("keep me\n")
    proc = run("fleet", str(fleet["bags"] / "veh1_20260102_good"), "--out", str(tmp_path))
    assert proc.returncode == 2 and "not a fleet folder" in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1
    proc = run("fleet", str(fleet["tmp"] / "nothing*"), "--out", str(tmp_path / "o"))
    assert proc.returncode == 2 and "matches nothing" in proc.stderr


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def test_runs_on_a_scheduler_and_two_workers(fleet) -> None:
    import psutil
    from distributed import Client

    port = _free_port()
    addr = f"tcp://127.0.0.1:{port}"
    dask = [sys.executable, "-m", "dask"]
    procs = [subprocess.Popen([*dask, "scheduler", "--host", "127.0.0.1", "--port", str(port),
                               "--no-dashboard"], env=ENV, stdout=subprocess.DEVNULL,
                              stderr=subprocess.DEVNULL)]
    try:
        for _ in range(2):
            procs.append(subprocess.Popen([*dask, "worker", addr, "--nthreads", "1",
                                           "--nworkers", "1", "--no-dashboard"], env=ENV,
                                          stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        with Client(addr, timeout="120s") as c:
            c.wait_for_workers(2, timeout=300)
        out = fleet["tmp"] / "cluster"
        bags = [str(fleet["bags"] / n) for n in ("veh1_20260102_good", "veh3_20260106_junk")]
        proc = run("fleet", *bags, "--out", str(out), "--scheduler", addr, "--json")
        assert proc.returncode == 0, proc.stderr
        s = json.loads(proc.stdout)
        assert (s["workers"], s["ok"], s["failed"]) == (2, 1, 1)
        ours = {p.pid for w in procs[1:] for p in [psutil.Process(w.pid),
                                                   *psutil.Process(w.pid).children(recursive=True)]}
        rows = [r for r in _rows(out) if r["row"] == "bag"]
        assert all(int(r["worker"].rsplit(":", 1)[1]) in ours for r in rows)
        good = next(r for r in rows if r["status"] == "ok")
        local = next(r for r in _rows(fleet["out"]) if r["bag"] == good["bag"] and r["row"] == "bag")
        assert good["theta01_dot_pp_rpm"] == local["theta01_dot_pp_rpm"]
        # the observer needs a measured hub speed, which these bags do not have: each bag
        # fails alone, saying so
        proc = run("fleet", bags[0], "--out", str(fleet["tmp"] / "observer"), "--scheduler",
                   addr, "--mode", "observer", "--json")
        assert proc.returncode == 0, proc.stderr
        row = _rows(fleet["tmp"] / "observer")[0]
        assert row["status"] == "failed" and "needs a measured hub speed" in row["error"], row
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in procs:
            try:
                p.wait(30)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait(30)


def test_interrupt_leaves_a_valid_table(fleet) -> None:
    """SIGINT to the whole process group (as a terminal's Ctrl-C): exit 130, one line, and
    a table of the bags that finished, each complete."""
    import signal
    import time

    bags = fleet["tmp"] / "many"
    for i in range(12):
        synth_bag(startup_trace(duration_s=DURATION), bags / f"b{i:02d}")
    out = fleet["tmp"] / "stopped"
    proc = subprocess.Popen([sys.executable, "-m", "powertrain_sim", "fleet", str(bags / "*"),
                             "--out", str(out), "--workers", "1"], env=ENV, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True)
    try:
        end = time.monotonic() + TIMEOUT
        while not list(out.glob("bags/*/result.json")) and time.monotonic() < end:
            time.sleep(0.1)
        os.killpg(proc.pid, signal.SIGINT)
        _, err = proc.communicate(timeout=300)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert proc.returncode == 130, err
    assert err.strip().splitlines() == ["powertrain-sim: interrupted; files closed"]
    rows = _rows(out)
    done = {p.parent.name for p in out.glob("bags/*/result.json")}
    assert 1 <= len(done) < 12 and {r["bag"] for r in rows if r["row"] == "bag"} == done
    assert all(r["status"] == "ok" for r in rows)
