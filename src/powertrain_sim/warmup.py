"""Compile, or load from numba's cache, every kernel the estimator's commands and the node
run, ahead of the first real input: ``powertrain-sim warmup`` (``make`` runs it after the
installation), so that a user's first ``estimate`` or live stream does not stop for a
compile of seconds (tens of seconds on a loaded machine).

It drives the code the commands run, on inputs of a few samples: the live path as the node
warms it before it reports ready (a block, then a single sample, their encoding and the
decoding of an output), open loop with both output filters and both models (the node's
``model``, ``simulate --model``) and in observer mode (the
ensemble's kernel: else ~30 s inside the first ``estimate --mode observer``), then
``synth`` and ``estimate`` on a 50 ms bag in a temporary folder, with both output filters.
Last, the SDOF study's kernels (``sdof``, ``hbm``, ``paper``). The cache is the folder
``_jitcache`` names (a hash of the package source), so a warm-up holds until the source
changes.
"""

from __future__ import annotations

import os
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from .params import DrivelineParams


def warm_live(params: DrivelineParams, model: str = "4dof", average: bool = True,
              stop: Callable[[], bool] = lambda: False, observer: bool = False) -> bool:
    """Compile (or load from the cache) every kernel of the live stream before its first
    sample (the node calls it before it reports ready), for the array layouts a stream
    uses: a block, then a single sample (with ``observer`` the observer's, with a hub speed
    and without); between kernels ``stop`` may end it early (returns False). The live
    path runs numba's dispatchers (``_jit.realize``): an ahead-of-time kernel's check of
    its arguments would cost the node microseconds at every sample."""
    from . import _jit
    from .bag.cdr import decode_joint_velocity
    from .live.monitor import Monitor
    from .observe import Observer
    from .outputs import encode_block, encode_uncertainty
    from .signals.orders import OrderTracker, clutch_band_hz, encode_columns

    _jit.realize()
    monitor = Monitor(params, model=model, average=average,
                      estimator=Observer(params) if observer else None)
    for ns, w in (([0, 1_000_000], [0.0, 1.0]), ([2_000_000], [1.0]), ([3_000_000], [1.0])):
        if stop():
            return False
        if observer and ns[0] < 3_000_000:  # the last sample: none, predicting only
            monitor.push_hub_ns(np.array(ns, dtype=np.int64), np.zeros(len(ns)))
        block, _ = monitor.push_ns(np.array(ns, dtype=np.int64), np.array(w))
        if stop():
            return False
        msgs = encode_block(block, params)
        decode_joint_velocity(msgs.messages("driveline/clutch"), "clutch_damper")
        if block.std is not None:
            encode_uncertainty(block.stamps_ns, block.std)
    if stop():
        return False
    # the order tracker's grid filling, its first columns (FFT, the Hann window) and their
    # encoding: else paid at the first column of the stream
    tracker = OrderTracker(clutch_band_hz(params))
    t = np.arange(300) * 1e-3
    encode_columns(tracker.update(t, np.sin(t), np.full(300, 80.0)), 0)
    return True


def warm_offline(params: DrivelineParams) -> None:
    """``synth`` and ``estimate`` (both output filters) on a 50 ms start-up bag; the exact
    reference's record kernels (``bench stepper``, ``bench accuracy``) on 3 samples."""
    from .integrate.reference import exact_reference
    from .offline import estimate_bag, synth_bag
    from .signals import startup_trace

    trace = startup_trace(duration_s=0.05)
    with tempfile.TemporaryDirectory(prefix="ptsim-warmup-") as tmp:
        bag = Path(tmp) / "in"
        synth_bag(trace, bag)
        for average in (True, False):
            estimate_bag(bag, Path(tmp) / f"out_{average}", params, average=average)
    exact_reference(params, trace.t[:3], trace.omega0[:3])


def warm_sdof() -> None:
    """The SDOF study's kernels: the chirp sweep's RK4 loop (a settled response at one
    frequency) and the harmonic balance's sampled restoring torque (one small solve)."""
    from .models.sdof import SdofParams
    from .study.sdof.hbm import HbmOptions, solve
    from .study.sdof.sweep import steady_state

    p = SdofParams(eta=0.5, zeta=0.1)
    steady_state(p, 1.0, settle_time=1.0)
    solve(p, 1.0, HbmOptions(n_max=2, n_points=16))


def kernels() -> list[Any]:
    """The package's numba dispatchers that hold a compiled (or cache-loaded) version."""
    if "numba" not in sys.modules:
        return []
    from numba.core.registry import CPUDispatcher

    found: dict[int, Any] = {}
    for name, module in list(sys.modules.items()):
        if name.startswith("powertrain_sim") and module is not None:
            for value in vars(module).values():
                if isinstance(value, CPUDispatcher) and value.signatures:
                    found[id(value)] = value
    return list(found.values())


def cache_counts() -> tuple[int, int]:
    """(versions compiled in this process, versions loaded from the cache), over the
    dispatchers Python called directly (the kernels they call are inlined in them)."""
    compiled = loaded = 0
    for d in kernels():
        compiled += sum(d.stats.cache_misses.values())
        loaded += sum(d.stats.cache_hits.values())
    return compiled, loaded


def warm_up(params: DrivelineParams, stop: Callable[[], bool] = lambda: False) -> dict[str, Any]:
    """Every stage in turn (``stop`` may end it between stages); what it did, as JSON."""
    t0 = time.perf_counter()
    stages = (lambda: warm_live(params), lambda: warm_live(params, average=False),
              lambda: warm_live(params, model="2dof"),
              lambda: warm_live(params, model="2dof", average=False),
              lambda: warm_live(params, observer=True), lambda: warm_offline(params),
              warm_sdof)
    done = 0
    for stage in stages:
        if stop():
            break
        stage()
        done += 1
    compiled, loaded = cache_counts()
    result = {"wall_s": time.perf_counter() - t0, "complete": done == len(stages),
              "compiled": compiled, "loaded_from_cache": loaded,
              "cache_dir": os.environ.get("NUMBA_CACHE_DIR", "")}
    if done == len(stages):
        result["ahead_of_time"] = build_ahead()
        result["wall_s"] = time.perf_counter() - t0
    return result


def build_ahead() -> dict[str, Any]:
    """The ahead-of-time module of ``estimate``'s kernels (``_jit``), from the versions the
    stages compiled; kept where one of this source exists. What happened, as JSON (an
    ``error`` where it could not be built, e.g. without a C compiler: numba's JIT then
    serves every command, as before)."""
    import warnings

    from . import _jit

    if _jit.ahead():
        return {"built": False, "exports": sum(len(v) for v in _jit.ahead().values()),
                "folder": str(_jit.folder())}
    found = {k.name: k.dispatcher for k in _jit.kernels() if k.name in _jit.AHEAD}
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # numba.pycc's pending deprecation
            built = _jit.build_ahead(found)
    except Exception as exc:
        return {"built": False, "error": f"{type(exc).__name__}: {exc}"}
    _jit.forget_ahead()
    return {"built": True, **built}
