"""Soak: the main job and the test suite, run again and again, counting failures.

    .venv/bin/python tools/soak.py --demos 40 --tests 5 [--out DIR]

Demos: half with cold caches (a fresh NUMBA_CACHE_DIR and PYTHONPYCACHEPREFIX, so the
node compiles its kernels and every module its bytecode anew), half of those with a CPU
hog beside them (one busy process per core). A demo passes when it exits 0, reports its
start-up event and names a recorded bag that reads. Tests: `make test` in this checkout.
Each run's output goes to DIR (default: a temporary folder); the summary is JSON on stdout.
Not part of CI's default run (it takes ~30 min for 40 demos and 5 suites on 2 cores).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
HOG = "import time\nend = time.monotonic() + 600\nwhile time.monotonic() < end: pass\n"


def demo(i: int, cold: bool, hog: bool, out: Path) -> dict:
    env = {**os.environ, "ROS_DOMAIN_ID": str(100 + i % 100),
           "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    if cold:
        env["NUMBA_CACHE_DIR"] = tempfile.mkdtemp(prefix="soak_numba_")
        env["PYTHONPYCACHEPREFIX"] = tempfile.mkdtemp(prefix="soak_pyc_")
    hogs = [subprocess.Popen([sys.executable, "-c", HOG]) for _ in range(os.cpu_count() or 1)] if hog else []
    rec = out / f"demo_{i:02d}"
    t0 = time.monotonic()
    try:
        proc = subprocess.run([sys.executable, "-m", "powertrain_sim", "demo", "--out", str(rec)],
                              capture_output=True, text=True, env=env, cwd=ROOT, timeout=900)
    finally:
        for h in hogs:
            h.kill()
            h.wait()
    log = proc.stdout + proc.stderr
    (out / f"demo_{i:02d}.log").write_text(log)
    bag = re.search(r"recorded bag: (\S+)", log)
    ok = proc.returncode == 0 and "start-up event summary" in log and bag is not None
    if ok:
        info = subprocess.run([sys.executable, "-m", "powertrain_sim", "bag", "info", bag.group(1)],
                              capture_output=True, text=True, env=env)
        ok = info.returncode == 0
    got = re.search(r"outputs received by the demo: (\d+) of (\d+)", log)
    return {"run": i, "cold": cold, "hog": hog, "ok": ok, "exit": proc.returncode,
            "wall_s": round(time.monotonic() - t0, 1),
            "received": f"{got.group(1)}/{got.group(2)}" if got else None}


def suite(i: int, out: Path) -> dict:
    t0 = time.monotonic()
    proc = subprocess.run(["make", "test"], capture_output=True, text=True, cwd=ROOT, timeout=3600)
    log = proc.stdout + proc.stderr
    (out / f"test_{i:02d}.log").write_text(log)
    last = [line for line in log.splitlines() if " passed" in line or " failed" in line]
    return {"run": i, "ok": proc.returncode == 0, "exit": proc.returncode,
            "wall_s": round(time.monotonic() - t0, 1), "result": last[-1] if last else None}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--demos", type=int, default=40)
    ap.add_argument("--tests", type=int, default=5)
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args()
    out = args.out or Path(tempfile.mkdtemp(prefix="powertrain_soak_"))
    out.mkdir(parents=True, exist_ok=True)
    demos = []
    for i in range(args.demos):
        cold = i % 2 == 1  # every other run cold, and every other cold run with the hog
        demos.append(demo(i, cold, cold and i % 4 == 3, out))
        print(json.dumps(demos[-1]), file=sys.stderr, flush=True)
    tests = []
    for i in range(args.tests):
        tests.append(suite(i, out))
        print(json.dumps(tests[-1]), file=sys.stderr, flush=True)
    summary = {"demos_passed": sum(d["ok"] for d in demos), "demos": len(demos),
               "tests_passed": sum(t["ok"] for t in tests), "tests": len(tests),
               "logs": str(out), "demo_runs": demos, "test_runs": tests}
    print(json.dumps(summary, indent=1))
    return 0 if summary["demos_passed"] == len(demos) and summary["tests_passed"] == len(tests) else 1


if __name__ == "__main__":
    sys.exit(main())
