"""Benchmark of ``import`` and ``export`` (powertrain_sim.io) on a synthetic start-up."""

from __future__ import annotations

import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from ..io import export_bag, import_measurement
from ..offline import estimate_bag
from ..params import DrivelineParams
from ..signals import startup_trace
from ..signals.inputs import RPM
from . import machine

DURATION_S = 60.0


def run_io_bench(params: DrivelineParams, duration_s: float = DURATION_S) -> dict[str, Any]:
    """Wall-clock of importing a ``duration_s`` 1 kHz start-up with a hub channel (MDF4
    written by asammdf, and CSV), and of exporting its estimate to every format, per topic
    and wide. The files, a warm-up import and the estimate are made outside the timing."""
    import asammdf

    tr = startup_trace(duration_s=duration_s)
    out: dict[str, Any] = {}
    with tempfile.TemporaryDirectory(prefix="ptsim-bench-") as tmp:
        d = Path(tmp)
        m = asammdf.MDF(version="4.10")
        m.append([asammdf.Signal(tr.omega0 / RPM, tr.t, name="EngineSpeed", unit="rpm"),
                  asammdf.Signal(0.98 * tr.omega0 / RPM, tr.t, name="ClutchHubSpeed", unit="rpm")])
        m.save(d / "run.mf4")
        m.close()
        rows = np.column_stack([tr.t, tr.omega0 / RPM, 0.98 * tr.omega0 / RPM])
        np.savetxt(d / "run.csv", rows, delimiter=",", header="t_s,EngineSpeed_rpm,ClutchHubSpeed_rpm",
                   comments="", fmt="%.17g")
        (d / "warm.csv").write_text("t_s,omega0_rpm\n0,1\n0.001,2\n")
        import_measurement(d / "warm.csv", d / "warm")  # imports and compiled code: not timed
        for suffix in ("mf4", "csv"):
            t0 = time.perf_counter()
            import_measurement(d / f"run.{suffix}", d / f"bag_{suffix}")
            out[f"import_{suffix}_s"] = time.perf_counter() - t0
        estimate_bag(d / "bag_mf4", d / "est", params)
        for fmt in ("parquet", "csv", "mf4"):
            for wide in (False, True):
                t0 = time.perf_counter()
                export_bag(d / "est", d / f"e{int(wide)}.{fmt}", as_wide=wide)
                out[f"export_{fmt}{'_wide' if wide else ''}_s"] = time.perf_counter() - t0
    return {**out, "input_duration_s": duration_s, "samples": int(tr.t.size), "machine": machine()}
