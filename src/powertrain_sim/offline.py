"""Bag in, bag out: the offline twin of the live node, and the synthetic vehicle bags.

``estimate_bag`` reads flywheel samples from a bag, drives the same ``Estimator`` the node
uses, block by block, and writes a rosbag2 bag with the input topic (raw bytes, original
log times) and every output topic of ``messages`` stamped with the model time of the
sample (the metric topics: the sliding window of ``metrics_window_s``), and the order
tracks on ``driveline/orders`` (``signals.orders``, as the node publishes them; off with
``orders_rate_hz`` 0). Where the bag has a measured clutch-hub speed
(``/clutch_hub/joint_states``, ``bag.read_hub``) it is copied too, pushed to the estimator
after each block, and its residuals are written on ``/driveline/residuals`` (open loop;
the observer consumes the hub speed instead). Deterministic: two runs on one bag give the
same message data.
"""

from __future__ import annotations

import json
import sys
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from itertools import pairwise
from pathlib import Path
from typing import Any

import numpy as np

from . import __version__, interrupt
from .bag import (
    HUB_JOINT,
    HUB_TOPIC,
    SENSOR_DATA,
    BagError,
    BagWriter,
    Qos,
    Topic,
    bag_summary,
    read_flywheel,
    read_hub,
)
from .bag.cdr import JointStateLayout
from .estimator import Estimator, Residuals
from .models import frame as F
from .observe import Observer, ObserverConfig
from .outputs import JOINT_STATE, OUTPUT_TOPICS, RESIDUALS_TOPIC, encode_block, encode_residuals, stamps_ns
from .params import DrivelineParams
from .signals import FlywheelTrace
from .signals.median import median
from .signals.orders import ORDERS_TOPIC, OrderTracker, clutch_band_hz, encode_columns
from .signals.residuals import KEEP_S

#: 2026-01-01T00:00:00Z: the epoch of the synthetic bags (their clock starts there).
SYNTH_EPOCH_NS = 1_767_225_600 * 1_000_000_000
INPUT_TOPIC = "/flywheel/joint_states"
#: ``estimate --mode``: the model driven by the flywheel speed, or the observer (issue 14)
MODES = ("open-loop", "observer")


def provenance(params: DrivelineParams, extra: dict[str, Any] | None = None) -> dict[str, str]:
    """custom_data of every bag written: software version and the resolved parameters."""
    data = {"powertrain_sim.version": __version__,
            "powertrain_sim.params": json.dumps(params.to_dict(), sort_keys=True)}
    for k, v in (extra or {}).items():
        data[f"powertrain_sim.{k}"] = v if isinstance(v, str) else json.dumps(v, sort_keys=True)
    return data


def synth_bag(trace: FlywheelTrace, out: str | Path, joint: str = "flywheel") -> int:
    """Write a trace as a vehicle would publish it: JointState on /flywheel/joint_states."""
    layout = JointStateLayout.build((joint,))
    ns = SYNTH_EPOCH_NS + stamps_ns(trace.t)
    n = trace.t.size
    payloads = layout.encode(ns, np.zeros((n, 1)), trace.omega0[:, None], np.zeros((n, 1)))
    custom = {"powertrain_sim.version": __version__,
              "powertrain_sim.synthetic": f"{trace.name} trace, {trace.rate_hz:g} Hz"}
    with BagWriter(out, [Topic(INPUT_TOPIC, JOINT_STATE, SENSOR_DATA)], custom_data=custom) as w:
        w.write_many([INPUT_TOPIC], ns, payloads)
    if w.error:
        raise BagError(w.error)
    return n


@dataclass
class EstimateResult:
    summary: dict[str, Any]
    error: str | None  # a write error; the estimation itself went on to the end


def progress_bar(done: float, total: float) -> None:
    """A one-line progress bar on stderr (for terminals)."""
    width = 30
    frac = min(1.0, done / total) if total > 0 else 1.0
    sys.stderr.write(f"\r[{'#' * int(frac * width):<{width}}] {frac * 100:5.1f} %")
    sys.stderr.flush()


def estimate_bag(
    bag: str | Path,
    out: str | Path,
    params: DrivelineParams,
    input_topic: str | None = None,
    joint: str = "flywheel",
    output_rate_hz: float | None = None,
    average: bool = True,
    block_s: float = 0.5,
    compression: str = "",
    progress: Callable[[float, float], None] | None = None,
    hub_topic: str | None = None,
    hub_joint: str = HUB_JOINT,
    residual_window_s: float = 0.2,
    metrics_window_s: float = 1.5,
    orders_rate_hz: float = 15.0,
    mode: str = "open-loop",
    observer: ObserverConfig | None = None,
) -> EstimateResult:
    """Run the estimator over a bag and record input and outputs; see the module doc.

    ``mode`` "observer": the ``Observer`` fed the measured hub speed of the bag's
    ``HUB_TOPIC`` (a bag without one is refused in one line); its frames are the
    posterior means at the input stamps (no substep averaging, one frame per sample)."""
    t_wall = time.perf_counter()
    if mode not in MODES:
        raise BagError(f"mode must be one of {', '.join(MODES)}, got {mode!r}")
    if mode == "observer":
        topics_in = {t["topic"]: t["count"] for t in bag_summary(bag)["topics"]}
        if not topics_in.get(HUB_TOPIC):
            raise BagError(f"{bag}: --mode observer needs a measured hub speed on {HUB_TOPIC}; "
                           "the bag has none (use --mode open-loop)")
    src = read_flywheel(bag, input_topic, joint)
    hub = read_hub(bag, hub_topic, hub_joint)
    ns = src.stamps_ns
    if ns.size < 2:
        raise BagError(f"{bag}: fewer than two usable samples on {src.topic}")
    dt = np.diff(ns)
    rate_in = median(1e9 / dt[dt > 0])
    n_out = 1
    if output_rate_hz is not None:
        ratio = output_rate_hz / rate_in
        n_out = round(ratio)
        if n_out < 1 or abs(ratio - n_out) > 0.01 * ratio:
            raise BagError(f"--output-rate-hz {output_rate_hz:g}: must be a whole multiple of the "
                           f"input rate ({rate_in:.6g} Hz)")
    est: Estimator | Observer
    hub_at: np.ndarray | None = None
    if mode == "observer":
        if n_out != 1:
            raise BagError("--output-rate-hz: the observer outputs at the input rate only")
        est = Observer(params, observer, metrics_window_s=metrics_window_s)
        hub_at = hub_at_stamps(read_flywheel(bag, HUB_TOPIC, HUB_JOINT), ns)
        average = False
        hub = None  # the observer consumes it: no open-loop residuals
    else:
        # no hub in the bag: no measured sample will come, no estimate waits for one
        est = Estimator(params, n_out=n_out, average=average, metrics_window_s=metrics_window_s,
                        residual_window_s=residual_window_s,
                        residual_keep_s=KEEP_S if hub is not None else 0.0)
    tracker = OrderTracker(clutch_band_hz(params), rate_hz=orders_rate_hz) if orders_rate_hz else None
    in_qos = Qos(**_qos_args(src.qos)) if src.qos else SENSOR_DATA
    topics = [Topic(src.topic, src.msgtype, in_qos)]
    topics += [Topic("/" + name, typ) for name, typ in OUTPUT_TOPICS]
    if tracker is not None:
        topics.append(Topic("/" + ORDERS_TOPIC, JOINT_STATE))
    if hub is not None:
        topics += [Topic(hub.topic, hub.msgtype, Qos(**_qos_args(hub.qos)) if hub.qos else SENSOR_DATA),
                   Topic("/" + RESIDUALS_TOPIC[0], RESIDUALS_TOPIC[1])]
    hub_cut = 0  # hub samples pushed (by stamp order) and raw messages copied so far
    hub_raw_cut = 0
    res_sq, res_n = 0.0, 0
    res_max_rms = 0.0
    hub_sorted = hub is None or _sorted(hub.stamps_ns)  # else all at once: the tracker sorts
    custom = provenance(params, {"input_bag": str(Path(bag).name), "input_topic": src.topic,
                                 "output_rate_hz": rate_in * n_out, "output_filter":
                                 "mean over substeps" if average else "none",
                                 "metrics_window_s": est.window.window_s, "mode": mode})
    if isinstance(est, Observer):
        custom["powertrain_sim.observer"] = json.dumps(asdict(est.config), sort_keys=True)
    writer = BagWriter(out, topics, custom_data=custom, compression=compression)
    # blocks of block_s in arrival order (stamps may jump: the gate sorts that out)
    cuts = np.flatnonzero(np.diff((ns - ns[0]) // int(block_s * 1e9)) != 0) + 1
    edges = np.concatenate([[0], cuts, [ns.size]])  # increasing: 0 < cuts < ns.size
    raw_cut = 0
    out_names = ["/" + name for name, _ in OUTPUT_TOPICS]
    try:
        for a, b in pairwise(edges):
            interrupt.check()  # a signal stops between two blocks: the bag is closed below
            if hub_at is None:
                assert isinstance(est, Estimator)
                block = est.push_ns(ns[a:b], src.omega0[a:b])
            else:
                assert isinstance(est, Observer)
                block = est.push_ns(ns[a:b], src.omega0[a:b], hub_at[a:b])
            if b == ns.size:
                est.finish()
            msgs = encode_block(block, params)
            end_ns = int(msgs.stamps_ns[-1]) if msgs.stamps_ns.size else -1
            raw_end = raw_cut + int(np.searchsorted(src.log_ns[raw_cut:], end_ns, side="right"))
            if b == ns.size:
                raw_end = len(src.raw)
            _write_block(writer, src, raw_cut, raw_end, msgs, out_names)
            if hub is not None:  # the hub samples up to this block's last frame (all at the end)
                assert isinstance(est, Estimator)  # open loop: the observer has no residuals
                last = b == ns.size
                h_end = hub.stamps_ns.size if last or not hub_sorted else int(np.searchsorted(
                    hub.stamps_ns, end_ns, side="right"))
                res = est.push_hub_ns(hub.stamps_ns[hub_cut:h_end], hub.omega0[hub_cut:h_end])
                hub_cut = max(hub_cut, h_end)
                if last:
                    est.residuals.finish()
                res = _joined_residuals(block.residuals, res)
                h_raw = len(hub.raw) if last else int(np.searchsorted(hub.log_ns, end_ns, side="right"))
                writer.write_many([hub.topic], hub.log_ns[hub_raw_cut:h_raw], hub.raw[hub_raw_cut:h_raw])
                hub_raw_cut = max(hub_raw_cut, h_raw)
                if res.size:
                    writer.write_many(["/" + RESIDUALS_TOPIC[0]], res.stamps_ns, encode_residuals(res))
                    res_sq += float(np.sum(res.residual ** 2))
                    res_n += res.size
                    res_max_rms = max(res_max_rms, float(res.rms.max()))
            if tracker is not None and block.frames.shape[0]:
                cols = tracker.update(block.frames[:, 0], block.published[:, F.OMEGA0]
                                      - block.published[:, F.OMEGA1], block.published[:, F.OMEGA0])
                if cols:
                    ons, rows = encode_columns(cols, est.origin_ns or 0)
                    writer.write_many(["/" + ORDERS_TOPIC], ons, rows)
            writer.flush()  # one chunk per block
            raw_cut = raw_end
            if progress is not None:
                progress(b, ns.size)
        writer.custom_data.update(provenance(params, {"input_counts": {**est.counts.as_dict(),
                                                                       **src.skipped}}))
    finally:
        writer.close()
    wall = time.perf_counter() - t_wall
    duration = float(ns.max() - ns.min()) * 1e-9
    try:
        metrics, last = est.since_start_metrics().to_json(), est.windowed_metrics().to_json()
    except ValueError:
        metrics, last = {}, {}
    summary = {
        "input_bag": str(bag), "output_bag": str(out), "input_topic": src.topic, "mode": mode,
        "samples": int(ns.size), "duration_s": duration,
        "input_counts": {**est.counts.as_dict(), **src.skipped},
        "resets": est.counts.resets, "messages_written": sum(writer.counts.values()),
        "messages_dropped": writer.dropped, "metrics_since_start": metrics,
        "metrics_last_window": last, "metrics_window_s": est.window.window_s,
        "wall_s": wall, "real_time_factor": duration / wall if wall > 0 else float("inf"),
    }
    if hub is not None and isinstance(est, Estimator):
        summary["hub"] = {"topic": hub.topic, "samples": int(hub.stamps_ns.size),
                          "residuals": res_n, "no_residual": est.residuals.late,
                          "residual_rms_rad_s": (res_sq / res_n) ** 0.5 if res_n else None,
                          "residual_window_rms_max_rad_s": res_max_rms if res_n else None,
                          "residual_window_s": residual_window_s, "skipped": hub.skipped}
    if isinstance(est, Observer):
        summary["observer"] = {**asdict(est.config), "member_resets": est.member_resets}
    return EstimateResult(summary, writer.error)


def _sorted(a: np.ndarray) -> bool:
    return bool(np.all(np.diff(a) >= 0))


def _joined_residuals(a: Residuals, b: Residuals) -> Residuals:
    """Two sets of residuals in stamp order (those a block covered, then those pushed)."""
    if a.size == 0:
        return b
    if b.size == 0:
        return a
    return Residuals(*(np.concatenate([x, y]) for x, y in ((a.stamps_ns, b.stamps_ns),
                                                           (a.residual, b.residual), (a.rms, b.rms))))


def hub_at_stamps(hub: Any, stamps_ns: np.ndarray) -> np.ndarray:
    """The measured hub speed at the flywheel stamps: its own value where a stamp matches,
    linear between its samples, NaN outside their span or across a gap of > 5 intervals."""
    hs, hw = hub.stamps_ns, hub.omega0
    order = np.argsort(hs, kind="stable")
    hs, hw = hs[order], hw[order]
    out = np.full(stamps_ns.shape, np.nan)
    if hs.size == 0:
        return out
    t0 = int(hs[0])
    x, xs = (stamps_ns - t0).astype(np.float64), (hs - t0).astype(np.float64)
    inside = (stamps_ns >= hs[0]) & (stamps_ns <= hs[-1])
    out[inside] = np.interp(x[inside], xs, hw)
    if hs.size > 1:
        step = float(np.median(np.diff(xs)))
        j = np.clip(np.searchsorted(xs, x, side="right"), 1, xs.size - 1)
        gap = (xs[j] - xs[j - 1]) > 5.0 * step
        out[inside & gap & (x != xs[j - 1])] = np.nan
    return out


def _qos_args(qos: list[dict[str, Any]]) -> dict[str, Any]:
    p = qos[0] if qos else {}
    out: dict[str, Any] = {}
    for key in ("reliability", "durability", "history"):
        if isinstance(p.get(key), str):
            out[key] = p[key]
    if isinstance(p.get("depth"), int):
        out["depth"] = p["depth"]
    return out


def _write_block(writer: BagWriter, src: Any, a: int, b: int, msgs: Any,
                 out_names: list[str]) -> None:
    """Input messages a:b, then each output topic of the block (one batch per topic)."""
    writer.write_many([src.topic], src.log_ns[a:b], src.raw[a:b])
    for name in out_names:
        writer.write_many([name], msgs.stamps_ns, msgs.topic_rows(name.lstrip("/")))
