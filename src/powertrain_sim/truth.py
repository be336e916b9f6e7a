"""Truth bags: a vehicle whose parameters are known, seen through its speed sensors.

``synth_vehicle_bag`` simulates a truth parameter set with the one ``Estimator`` on the
synthetic start-up input (``signals.inputs.startup_trace``) at a fine output rate
(``FINE`` outputs per input interval, instantaneous states), then measures the flywheel
and clutch-hub angle histories with tooth-timing sensors (``sensors``) onto the input's
uniform grid, and writes:

- ``/flywheel/joint_states`` (JointState, joint ``flywheel``) and
  ``/clutch_hub/joint_states`` (JointState, joint ``clutch_hub_joint``): the measured
  speeds (rad/s), as a vehicle publishes them;
- ``/truth/<output topic>`` for every output topic (``outputs.OUTPUT_TOPICS``, the same
  message layouts as the estimator's): the true states at the grid instants and the true
  running metrics, so that estimation error can be measured (``read_truth``).

custom_data: ``powertrain_sim.truth_params`` (never ``powertrain_sim.params``: a model run
on the bag must not take the truth for its own parameters), ``powertrain_sim.sensors`` and
``powertrain_sim.truth_metrics`` (the truth's start-up metrics, 0-1.5 s, at substep
resolution). A tooth pickup sees no direction: the sensors are given the travelled angle
(the integral of |omega|), so a shaft that turns back reads as a positive speed.
"""

from __future__ import annotations

import json
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from . import __version__
from .bag import HUB_JOINT, HUB_TOPIC, SENSOR_DATA, BagError, BagWriter, Topic
from .bag.cdr import JointStateLayout
from .estimator import Estimator
from .models import frame as F
from .offline import INPUT_TOPIC, SYNTH_EPOCH_NS
from .outputs import JOINT_STATE, OUTPUT_TOPICS, DrivelineRecording, encode_outputs, read_driveline
from .paper import STARTUP_WINDOW
from .params import DrivelineParams
from .sensors import ANGLE_POINTS, ToothSensor, measure, travelled
from .signals.inputs import startup_trace

TRUTH_PREFIX = "truth/"
#: model outputs per input interval for the true angle histories (20 kHz at a 1 kHz input)
FINE = ANGLE_POINTS


def simulate_truth(truth: DrivelineParams, rate_hz: float = 1000.0,
                   duration_s: float = 2.0) -> tuple[np.ndarray, np.ndarray, Any]:
    """The truth on the fine grid: (frames, the running metrics per frame (pp, r23, r34)
    as a (m, 3) array, the window metrics over the start-up window)."""
    trace = startup_trace(rate_hz=rate_hz, duration_s=duration_s)
    est = Estimator(truth, n_out=FINE, average=False)
    block = est.push(trace.t, trace.omega0)
    est.finish()
    running = np.column_stack([block.theta01_dot_pp, block.rattle_23, block.rattle_34])
    window = Estimator(truth, n_out=1, average=False)
    sel = trace.t <= STARTUP_WINDOW[1]
    window.push(trace.t[sel], trace.omega0[sel])
    return block.frames, running, window.window_metrics()


def synth_vehicle_bag(truth: DrivelineParams, out: str | Path, sensor: ToothSensor,
                      hub_sensor: ToothSensor | None = None, rate_hz: float = 1000.0,
                      duration_s: float = 2.0, compression: str = "zstd",
                      source: str = "") -> dict[str, Any]:
    """Write a truth bag (see the module doc); a summary."""
    hub_sensor = hub_sensor or ToothSensor(sensor.teeth, sensor.timer_resolution_s,
                                           sensor.jitter_s,
                                           None if sensor.seed is None else sensor.seed + 1,
                                           sensor.stamp)
    frames, running, metrics = simulate_truth(truth, rate_hz, duration_s)
    t = frames[:, F.T]
    theta0 = frames[:, F.THETA0]
    theta1 = theta0 - frames[:, F.THETA01]
    n = round(duration_s * rate_hz) + 1
    grid_ns = np.rint(np.arange(n) / rate_hz * 1e9).astype(np.int64)
    w0 = measure(sensor, t, travelled(theta0), grid_ns)
    w1 = measure(hub_sensor, t, travelled(theta1), grid_ns)
    ns = SYNTH_EPOCH_NS + grid_ns
    frame_ns = np.rint(t * 1e9).astype(np.int64)
    on_grid = np.flatnonzero(np.isin(frame_ns, grid_ns))
    _, first = np.unique(frame_ns[on_grid], return_index=True)  # a restart repeats a stamp
    on_grid = on_grid[first]
    if on_grid.size != n:
        raise BagError(f"truth: {on_grid.size} frames on the {n}-sample grid (expected all)")
    msgs = encode_outputs(frames[on_grid], running[on_grid, 0], running[on_grid, 1],
                          running[on_grid, 2], truth, ns)
    fly = JointStateLayout.build(("flywheel",)).encode(ns, np.zeros((n, 1)), w0[:, None])
    hub = JointStateLayout.build((HUB_JOINT,)).encode(ns, np.zeros((n, 1)), w1[:, None])
    sensors = {"flywheel": asdict(sensor), "clutch_hub": asdict(hub_sensor),
               "grid_hz": rate_hz}
    custom = {"powertrain_sim.version": __version__,
              "powertrain_sim.synthetic": f"vehicle truth{' ' + source if source else ''}: "
                                          f"start-up, {duration_s:g} s, {rate_hz:g} Hz",
              "powertrain_sim.truth_params": json.dumps(truth.to_dict(), sort_keys=True),
              "powertrain_sim.sensors": json.dumps(sensors, sort_keys=True),
              "powertrain_sim.truth_metrics": json.dumps(metrics.to_json(), sort_keys=True)}
    topics = [Topic(INPUT_TOPIC, JOINT_STATE, SENSOR_DATA), Topic(HUB_TOPIC, JOINT_STATE, SENSOR_DATA)]
    topics += [Topic("/" + TRUTH_PREFIX + name, typ) for name, typ in OUTPUT_TOPICS]
    with BagWriter(out, topics, custom_data=custom, compression=compression) as w:
        step = max(1, round(0.1 * rate_hz))  # 0.1 s of every topic per chunk, in time order
        for a in range(0, n, step):
            b = min(n, a + step)
            w.write_many([INPUT_TOPIC], ns[a:b], fly[a:b])
            w.write_many([HUB_TOPIC], ns[a:b], hub[a:b])
            for name, _ in OUTPUT_TOPICS:
                w.write_many(["/" + TRUTH_PREFIX + name], ns[a:b], msgs.rows[name][a:b])
            w.flush()
    if w.error:
        raise BagError(w.error)
    return {"bag": str(out), "samples": n, "duration_s": duration_s,
            "messages": n * (2 + len(OUTPUT_TOPICS)), "sensors": sensors,
            "truth_metrics": metrics.to_json()}


def read_truth(bag: str | Path) -> DrivelineRecording:
    """The true states of a truth bag (its ``/truth/...`` topics) as a recording."""
    return read_driveline(bag, prefix=TRUTH_PREFIX)
