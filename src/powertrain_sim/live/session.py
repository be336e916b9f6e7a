"""The live session: everything the node does with its input that is not ROS plumbing.

The node hands in raw input messages with their arrival time and a publish callback; the
session holds samples that arrive before simulated time has a clock, decodes them
(JointState or Float64 CDR, counted when unusable), steps the estimator (through the
``Monitor``), hands the output messages to the publisher, keeps the stamp -> publish
latency window, records input and outputs, and says what to report. An optional measured
clutch-hub speed (``receive_hub``) goes to the estimator's residual tracker; its residuals
are handed to ``on_residuals`` and recorded (``driveline/residuals``). In observer mode
(the monitor drives an ``Observer``) the hub speed goes to the observer instead (no
residuals), and every block's standard deviations are handed to ``on_uncertainty`` and
recorded (``driveline/uncertainty``). Tested without DDS.
"""

from __future__ import annotations

import datetime as dt
import math
import shutil
import struct
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..bag import RELIABLE, SENSOR_DATA, Qos, Topic
from ..bag.cdr import decode_joint_velocity, decode_one_velocity
from ..bag.recorder import Recorder
from ..estimator import Block
from ..outputs import (
    FLOAT64,
    JOINT_STATE,
    OUTPUT_TOPICS,
    RESIDUALS_TOPIC,
    UNCERTAINTY_TOPIC,
    OutputMessages,
    encode_block,
    encode_residuals,
    encode_uncertainty,
)
from ..signals.orders import ORDERS_TOPIC, encode_columns
from ..signals.residuals import Residuals
from .monitor import Event, Monitor

#: samples behind the stamp -> publish p50/p99 in /diagnostics
LATENCY_WINDOW = 10_000
#: input messages held while simulated time has no clock yet; beyond, counted as no_clock
MAX_UNCLOCKED = 1000
#: the recording closes a chunk this often (s), in its own process: a crash of that
#: process loses at most this much (the node's own crash loses only what it had not sent:
#: the recording process finalises the bag at the EOF)
LIVE_CHUNK_S = 0.1
#: the detectors (start-ups, shut-downs, orders, episodes, levels) run once the rows
#: stepped since they last ran span this much model time (s): the events come this much
#: later than the outputs; every row's outputs go out first
DETECT_EVERY_S = 0.05
#: order-track messages kept for the node to publish (it takes them after every drain)
MAX_ORDER_MESSAGES = 100
#: what the session counts besides the estimator's input gate
SKIPS = ("wrong_joint", "empty_velocity", "undecodable", "wrong_type", "lost_in_dds",
         "no_clock", "late_ticks", "stale_ticks", "internal_errors")
#: what the session counts of the measured hub speed input (reported as hub_skipped_*)
HUB_SKIPS = ("wrong_joint", "empty_velocity", "undecodable", "no_clock")

Publish = Callable[[OutputMessages], None]
Log = Callable[[str, bool], None]  # (text, is_error)
#: a tap sees every message the session records or hands out: (resolved topic, type, stamp
#: ns, CDR bytes); e.g. a live viewer's server. Called on the input path: it must not block
Tap = Callable[[str, str, int, bytes], None]
DIAGNOSTICS = ("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray")
EVENTS = ("driveline/events", "diagnostic_msgs/msg/DiagnosticStatus")
ORDERS = (ORDERS_TOPIC, JOINT_STATE)  # the order tracks (signals/orders.py), ~15 Hz
#: the events' QoS, as the node offers it: reliable, latched (transient local, last 10)
EVENTS_QOS = Qos(durability="transient_local", depth=10)
#: how often (s) the recording's free disk space is checked (a statvfs call, not per sample)
DISK_CHECK_S = 5.0


@dataclass(frozen=True)
class Emitted:
    """A topic the node publishes besides the outputs, recorded and shown to the taps."""

    topic: str  # as the node names it (relative or absolute)
    type: str
    qos: Qos = RELIABLE


#: everything ``emit`` records: one line here adds a topic to the recording
EMITTED = (
    Emitted(*DIAGNOSTICS),
    Emitted(*EVENTS, EVENTS_QOS),
    Emitted(*ORDERS),
)


@dataclass(frozen=True)
class InputSpec:
    """What arrives: ``float64`` (std_msgs/Float64 stamped on arrival, times ``scale`` to
    rad/s) or a JointState with the flywheel under ``joint``."""

    float64: bool = False
    scale: float = 1.0
    joint: str = "flywheel"

    @property
    def msgtype(self) -> str:
        """The ROS type name of the input."""
        return FLOAT64 if self.float64 else JOINT_STATE


@dataclass(frozen=True)
class RecordingSpec:
    """Where and under which (resolved) topic names the session records, and how.

    ``max_bytes``/``max_duration_s``: split into files of about this size or log-time span
    (0: no limit); ``compression``: MCAP chunk compression ('' or 'zstd'); the recording
    stops cleanly when the disk's free space falls under ``min_free_bytes``.
    """

    folder: Path
    input_topic: str
    best_effort: bool
    output_topics: dict[str, str]  # relative output topic -> resolved name
    custom_data: dict[str, str]
    emitted_topics: dict[str, str] = field(default_factory=dict)  # EMITTED topic -> resolved
    output_qos: Qos = RELIABLE
    max_bytes: int = 0
    max_duration_s: float = 0.0
    compression: str = ""
    min_free_bytes: int = 0
    hub_topic: str = ""  # the measured hub speed's resolved name ('' : not recorded)
    hub_best_effort: bool = True
    residual_topic: str = ""  # driveline/residuals, resolved
    uncertainty_topic: str = ""  # driveline/uncertainty, resolved ('': not an observer)


class LiveSession:
    """Input -> estimator -> publish and record, with the node's counters and latency."""

    def __init__(self, monitor: Monitor, spec: InputSpec, clock_ns: Callable[[], int],
                 wall: Callable[[], float], log: Log, recording: RecordingSpec | None = None,
                 hub_spec: InputSpec | None = None) -> None:
        self.monitor = monitor
        self.spec = spec
        self.hub_spec = hub_spec or InputSpec(joint="clutch_hub_joint")
        self.hub_skipped = dict.fromkeys(HUB_SKIPS, 0)
        #: called with the ``driveline/residuals`` messages (rows of CDR bytes) to publish
        self.on_residuals: Callable[[np.ndarray], None] | None = None
        #: called with the ``driveline/uncertainty`` messages (rows of CDR bytes) to publish
        self.on_uncertainty: Callable[[np.ndarray], None] | None = None
        self._hub_name = ""
        self._res_name = ""
        self._unc_name = ""
        self._predicting: bool | None = None  # observer: whether it last predicted only
        self._clock_ns = clock_ns  # the node's clock (simulated time: 0 before the first /clock)
        self._wall = wall  # steady seconds, for rates and throttling
        self._log = log
        self.skipped = dict.fromkeys(SKIPS, 0)
        self.pending: list[bytes] = []  # received, not yet stepped
        self.pending_ns: list[int] = []  # their arrival times (clock ns)
        self.unclocked: list[bytes] = []  # received under simulated time before any clock
        self.held: float | None = None  # fixed-rate mode: the latest speed (rad/s)
        self.last_input_wall: float | None = None
        self.stamp_latency: deque[float] = deque(maxlen=LATENCY_WINDOW)  # s, the last published
        self._warned: dict[str, float] = {}
        self.writer: Recorder | None = None
        self.record: Recorder | None = None  # the writer while it records
        self._names: dict[str, str] = {}
        self._out_ids: list[int] = []  # the recording's numbers of the output topics
        self._in_id: list[int] = []  # and of the input
        self._input_name = ""
        self._other: dict[str, str] = {}  # emitted topic (relative) -> resolved name
        self._min_free = 0
        self._disk_checked = -math.inf
        #: why the recording stopped before the end (disk low, a write failed), or None
        self.recording_stopped: str | None = None
        self.disk_free: int | None = None  # bytes, at the last check
        self.taps: list[Tap] = []
        #: order-track messages (CDR) of the last drain, for the node to publish
        self.order_messages: list[bytes] = []
        if recording is not None:
            self._open(recording)

    @property
    def estimator(self) -> Any:
        """The estimator behind the monitor."""
        return self.monitor.estimator

    # --- input ------------------------------------------------------------------------------
    def receive(self, raw: bytes) -> None:
        """Queue one input message at its arrival time (held while there is no clock)."""
        now_ns = self._clock_ns()
        if now_ns == 0:  # simulated time before the first /clock (served by the other thread)
            if len(self.unclocked) < MAX_UNCLOCKED:
                self.unclocked.append(raw)  # held: logged at the first /clock
            else:
                self.count("no_clock", 1)
            return
        if self.unclocked:
            self.pending += self.unclocked
            self.pending_ns += [now_ns] * len(self.unclocked)
            self.unclocked = []
        self.pending.append(raw)
        self.pending_ns.append(now_ns)
        self.last_input_wall = self._wall()

    def receive_hub(self, raw: bytes) -> None:
        """One measured hub speed message: recorded, decoded, its residuals (and any others
        now computable) handed out. Stamped as the flywheel input is."""
        now_ns = self._clock_ns()
        if now_ns == 0:
            self._count_hub("no_clock", 1)
            return
        arrivals = np.array([now_ns], dtype=np.int64)
        if self.record is not None and self._hub_name:
            self.record.add([self._hub_name], arrivals, [raw])
        for tap in self.taps:
            tap(self._hub_name, self.hub_spec.msgtype, now_ns, raw)
        ns, w = self._decode([raw], arrivals, self.hub_spec, self._count_hub)
        if ns.size:
            self._residuals(self.monitor.push_hub_ns(ns, w))

    def _count_hub(self, reason: str, n: int) -> None:
        if n <= 0:
            return
        self.hub_skipped[reason] += n
        self.warn("hub_" + reason, f"clutch hub input skipped: {reason} "
                                   f"({self.hub_skipped[reason]} so far)")

    def _residuals(self, res: Residuals) -> None:
        if res.size == 0:
            return
        rows = encode_residuals(res)
        if self.on_residuals is not None:
            self.on_residuals(rows)
        if self.record is None and not self.taps:
            return
        data = [bytes(r) for r in rows]
        if self.record is not None and self._res_name:
            self.record.add([self._res_name] * res.size, res.stamps_ns, data)
        for tap in self.taps:
            for t_ns, d in zip(res.stamps_ns.tolist(), data, strict=True):
                tap(self._res_name, RESIDUALS_TOPIC[1], t_ns, d)

    def _uncertainty(self, stamps_ns: np.ndarray, std: np.ndarray) -> None:
        rows = encode_uncertainty(stamps_ns, std)
        if self.on_uncertainty is not None:
            self.on_uncertainty(rows)
        if (self.record is None or not self._unc_name) and not self.taps:
            return
        data = [bytes(r) for r in rows]
        if self.record is not None and self._unc_name:
            self.record.add([self._unc_name] * len(data), stamps_ns, data)
        for tap in self.taps:
            for t_ns, d in zip(stamps_ns.tolist(), data, strict=True):
                tap(self._unc_name, UNCERTAINTY_TOPIC[1], t_ns, d)

    def drain(self, publish: Publish, step: bool = True) -> list[Event]:
        """Record, decode and (``step``) step every pending message, in arrival order;
        without ``step`` (fixed-rate mode) only the latest speed is kept. The events found.
        The recording's writes come after the publish: no sample waits for them."""
        events = self._drain(publish, step)
        if self.record is not None:
            self.record.settle()
        return events

    def _drain(self, publish: Publish, step: bool) -> list[Event]:
        if not self.pending:
            return []
        raws, arrivals = self.pending, self.pending_ns
        self.pending, self.pending_ns = [], []
        if len(raws) == 1 and step:  # the node's usual drain: one message, plain numbers
            raw, arrival = raws[0], arrivals[0]
            if self.record is not None:
                self.record.add_at(self._in_id, arrival, raws)
            for tap in self.taps:
                tap(self._input_name, self.spec.msgtype, arrival, raw)
            if (one := self._decode_one(raw, arrival)) is not None:
                jumps = self.estimator.counts.time_resets
                return self._stepped(self.monitor.step_one_ns(*one), jumps, publish)
            ns, w = self._decode(raws, np.array(arrivals, dtype=np.int64))  # counted there
            return self._step(ns, w, publish)
        at = np.array(arrivals, dtype=np.int64)
        if self.record is not None:
            self.record.add([self._input_name] * len(raws), at, raws)
        for tap in self.taps:
            for t_ns, raw in zip(arrivals, raws, strict=True):
                tap(self._input_name, self.spec.msgtype, t_ns, raw)
        ns, w = self._decode(raws, at)
        if not step:
            if w.size:
                self.held = float(w[-1])
            return []
        return self._step(ns, w, publish)

    def tick(self, publish: Publish, period_s: float, stale_after_s: float,
             last_tick: float | None) -> list[Event]:
        """Fixed-rate mode: one step to the clock's now with the latest speed held."""
        now = self._wall()
        if last_tick is not None and now - last_tick > 1.5 * period_s:
            self.skipped["late_ticks"] += 1
        if self.last_input_wall is None or now - self.last_input_wall > stale_after_s:
            self.skipped["stale_ticks"] += 1
        self.drain(publish, step=False)
        if self.held is None:
            return []
        return self._step(np.array([self._clock_ns()], dtype=np.int64), np.array([self.held]),
                          publish)

    def _decode(self, raws: list[bytes], arrivals: np.ndarray, spec: InputSpec | None = None,
                count: Callable[[str, int], None] | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Stamps (int64 ns) and speeds (rad/s) of the usable messages of the input ``spec``
        (the flywheel's by default); the others counted by ``count``."""
        spec = spec or self.spec
        count = count or self.count
        if spec.float64:
            ok = np.array([len(r) == 12 for r in raws])
            count("undecodable", int((~ok).sum()))
            w = np.frombuffer(b"".join(r[4:12] for r, k in zip(raws, ok, strict=True) if k), "<f8")
            return arrivals[ok], w * spec.scale
        joint = spec.joint
        t, w, status = decode_joint_velocity(raws, joint)
        if len(raws) == 1 and status[0] == 0:  # the usual call: nothing to count
            return t, w
        count("wrong_joint", int((status == 1).sum()))
        count("empty_velocity", int((status == 2).sum()))
        for i in np.flatnonzero(status == 3):  # other layouts: the general decoder
            status[i], t[i], w[i] = _general(raws[i], joint)
            if status[i] > 0:
                count(("", "wrong_joint", "empty_velocity", "undecodable")[status[i]], 1)
        keep = status == 0
        return t[keep], w[keep]

    def _decode_one(self, raw: bytes, arrival_ns: int) -> tuple[int, float] | None:
        """``_decode`` of one flywheel message that decodes as it should: (stamp ns, rad/s)
        as Python numbers, the same values; None where ``_decode`` would count it."""
        spec = self.spec
        if spec.float64:
            if len(raw) != 12:
                return None
            return arrival_ns, struct.unpack_from("<d", raw, 4)[0] * spec.scale
        t, w, status = decode_one_velocity(raw, spec.joint)
        return (t, w) if status == 0 else None

    # --- stepping ---------------------------------------------------------------------------
    def _step(self, ns: np.ndarray, w: np.ndarray, publish: Publish) -> list[Event]:
        if ns.size == 0:
            return []
        jumps = self.estimator.counts.time_resets
        return self._stepped(self.monitor.step_ns(ns, w), jumps, publish)

    def _stepped(self, block: Block, jumps: int, publish: Publish) -> list[Event]:
        """A stepped block's outputs published first, then the rest: latency, recording,
        residuals, warnings, and the detectors once ``DETECT_EVERY_S`` of rows wait."""
        if block.frames.shape[0]:
            msgs = encode_block(block, self.estimator.params)
            publish(msgs)
            if block.std is not None:
                self._uncertainty(msgs.stamps_ns, block.std)
            # input stamp -> publish, meaningful when the stamps are this machine's clock
            now_ns = self._clock_ns()
            if msgs.stamps_ns.size == 1:
                self.stamp_latency.append((now_ns - int(msgs.stamps_ns[0])) * 1e-9)
            else:
                self.stamp_latency.extend(((now_ns - msgs.stamps_ns) * 1e-9).tolist())
            if self.record is not None:
                self._record_outputs(msgs)
            if self.taps:
                stamps = msgs.stamps_ns.tolist()
                for topic, typ in OUTPUT_TOPICS:
                    for t_ns, data in zip(stamps, msgs.messages(topic), strict=True):
                        for tap in self.taps:
                            tap(self._names.get(topic, "/" + topic), typ, t_ns, data)
        self._residuals(block.residuals)  # measured hub samples this block's frames covered
        if self.monitor.hub is not None and self.monitor.predicting_only != self._predicting:
            self._predicting = self.monitor.predicting_only
            hub = self._hub_name or "clutch_hub/joint_states"
            if self._predicting:  # at the start without a hub input: said once
                self.warn("observer_predicting", f"observer: no measured hub speed on {hub} "
                          "for the latest flywheel sample: predicting only", every_s=10.0)
            else:
                self.warn("observer_correcting", f"observer: correcting with the measured hub "
                          f"speed on {hub}", every_s=10.0)
        counts = self.estimator.counts
        if counts.time_resets > jumps:  # once per jump: a loop, a restarted publisher, /clock
            self._log(f"input time jumped back: the model was re-initialised "
                      f"({counts.time_resets} time resets so far)", False)
        return self.detect(DETECT_EVERY_S)

    def detect(self, due_s: float = 0.0) -> list[Event]:
        """The monitor's detectors on the rows stepped since they last ran, once those span
        ``due_s`` of model time (0: now): their events; the order tracks they finished
        recorded, tapped and kept for the node to publish (``order_messages``)."""
        events = self.monitor.detect(due_s)
        if self.monitor.order_columns:  # a few a second
            ons, rows = encode_columns(self.monitor.order_columns, self.estimator.origin_ns or 0)
            for t_ns, row in zip(ons.tolist(), rows, strict=True):
                data = row.tobytes()
                self.order_messages.append(data)
                self.emit(ORDERS[0], t_ns, data)
            del self.order_messages[:-MAX_ORDER_MESSAGES]  # a driver that never takes them
        return events

    def _record_outputs(self, msgs: OutputMessages) -> None:
        assert self.record is not None
        if msgs.stamps_ns.size == 1:  # the node's one row: ~2 us against ~12 us below
            self.record.add_at(self._out_ids, int(msgs.stamps_ns[0]), msgs.row_messages())
            return
        m = msgs.stamps_ns.size
        names = [n for _, n in self._names.items() for _ in range(m)]
        self.record.add(names, np.tile(msgs.stamps_ns, len(self._names)),
                        [d for topic in self._names for d in msgs.messages(topic)])

    def emit(self, topic: str, stamp_ns: int, data: bytes) -> None:
        """A message the node published besides the outputs (``DIAGNOSTICS``, ``EVENTS``,
        ``ORDERS``): recorded, and shown to the taps."""
        name = self._other.get(topic, topic)
        if self.record is not None and topic in self._other:
            self.record.add([name], np.array([stamp_ns], dtype=np.int64), [data])
        typ = next(e.type for e in EMITTED if e.topic == topic)
        for tap in self.taps:
            tap(name, typ, stamp_ns, data)

    # --- counting and reporting -------------------------------------------------------------
    def count(self, reason: str, n: int) -> None:
        """Count ``n`` skipped input messages for ``reason`` (and log it, throttled)."""
        if n <= 0:
            return
        self.skipped[reason] += n
        self.warn(reason, f"flywheel input skipped: {reason} ({self.skipped[reason]} so far)")

    def warn(self, key: str, text: str, every_s: float = 5.0, error: bool = False) -> None:
        """A throttled log line (rclpy's own throttle costs ~1.4 ms a call even when silent:
        it inspects the caller's frame)."""
        now = self._wall()
        if now - self._warned.get(key, -math.inf) < every_s:
            return
        self._warned[key] = now
        self._log(text, error)

    def report(self) -> dict[str, str]:
        """The session's values for /diagnostics (beside the monitor's status)."""
        extra = {f"skipped_{k}": str(v) for k, v in self.skipped.items()}
        if any(self.hub_skipped.values()):
            extra.update({f"hub_skipped_{k}": str(v) for k, v in self.hub_skipped.items()})
        if self.stamp_latency:
            p50, p99 = np.percentile(np.fromiter(self.stamp_latency, float), [50, 99]) * 1e3
            extra["stamp_to_publish_p50_ms"] = f"{p50:.3f}"
            extra["stamp_to_publish_p99_ms"] = f"{p99:.3f}"
        if self.writer is not None:
            if self.record is not None:
                self.record.flush()  # a slow stream reaches the open chunk at least this often
                self.check_recording()
            extra["recording"] = str(self.writer.dir)
            extra["recording_state"] = ("recording" if self.recording_stopped is None
                                        else f"stopped: {self.recording_stopped}")
            extra["recording_files"] = str(self.writer.file_count + (self.record is not None))
            extra["recording_bytes"] = str(self.writer.bytes_written)
            extra["recording_dropped"] = str(self.writer.dropped)
            if self.disk_free is not None:
                extra["recording_disk_free_mb"] = f"{self.disk_free / 1e6:.0f}"
            if self.writer.error:
                extra["recording_error"] = self.writer.error
        return extra

    def recording_alarm(self) -> tuple[int, str] | None:
        """(level, text) for /diagnostics while the recording is in trouble: ERROR once it
        stopped early, WARN while the disk is within twice ``min_free_bytes`` of full."""
        if self.writer is None:
            return None
        if self.recording_stopped is not None:
            return 2, f"recording stopped: {self.recording_stopped}"
        if self.disk_free is not None and self.disk_free < 2 * self._min_free:
            return 1, f"disk low: {self.disk_free / 1e6:.0f} MB free for the recording"
        return None

    def check_recording(self, force: bool = False) -> None:
        """Stop the recording cleanly (files finalised, metadata.yaml written) when a write
        failed or the disk's free space fell under the limit; checked every
        ``DISK_CHECK_S`` (a statvfs call), not per sample. The estimator goes on."""
        if self.writer is None or self.record is None:
            return
        if self.writer.error is not None:
            self._stop_recording(f"write failed ({self.writer.error})")
            return
        now = self._wall()
        if not force and now - self._disk_checked < DISK_CHECK_S:
            return
        self._disk_checked = now
        try:
            self.disk_free = shutil.disk_usage(self.writer.dir).free
        except OSError as exc:
            self._stop_recording(f"the bag folder is gone ({exc.strerror})")
            return
        if self.disk_free < self._min_free:
            self._stop_recording(f"disk low ({self.disk_free / 1e6:.0f} MB free, the limit is "
                                 f"{self._min_free / 1e6:.0f} MB)")

    def _stop_recording(self, why: str) -> None:
        assert self.writer is not None and self.record is not None
        self.record.flush()
        self.record = None
        self.writer.close()
        self.recording_stopped = why
        self._log(f"recording stopped, estimation goes on: {why}; the bag {self.writer.dir} "
                  f"holds everything before ({self.writer.dropped} messages not written)", True)

    # --- recording --------------------------------------------------------------------------
    def name_topics(self, input_topic: str, output_topics: dict[str, str],
                    emitted_topics: dict[str, str], hub_topic: str = "",
                    residual_topic: str = "", uncertainty_topic: str = "") -> None:
        """The resolved names that the recording and the taps use (relative topic ->
        resolved name, for the outputs and the ``EMITTED`` topics; the hub input, the
        residuals and the observer's uncertainty, '' for none); a recording sets them too."""
        self._input_name = input_topic
        self._hub_name, self._res_name = hub_topic, residual_topic
        self._unc_name = uncertainty_topic
        self._names = {n: output_topics[n] for n, _ in OUTPUT_TOPICS}
        self._other = {e.topic: emitted_topics.get(e.topic, "/" + e.topic.lstrip("/"))
                       for e in EMITTED}

    def _open(self, rec: RecordingSpec) -> None:
        stamp = dt.datetime.now(tz=dt.UTC).strftime("%Y%m%d_%H%M%S_%f")
        path = rec.folder / f"driveline_{stamp}"
        self.name_topics(rec.input_topic, rec.output_topics, rec.emitted_topics, rec.hub_topic,
                         rec.residual_topic, rec.uncertainty_topic)
        topics = [Topic(rec.input_topic, self.spec.msgtype,
                        SENSOR_DATA if rec.best_effort else RELIABLE)]
        topics += [Topic(rec.output_topics[n], t, rec.output_qos) for n, t in OUTPUT_TOPICS]
        if rec.hub_topic:  # declared always; messages only where a hub speed arrives
            topics.append(Topic(rec.hub_topic, self.hub_spec.msgtype,
                                SENSOR_DATA if rec.hub_best_effort else RELIABLE))
        if rec.residual_topic:
            topics.append(Topic(rec.residual_topic, RESIDUALS_TOPIC[1], rec.output_qos))
        if rec.uncertainty_topic:
            topics.append(Topic(rec.uncertainty_topic, UNCERTAINTY_TOPIC[1], rec.output_qos))
        # everything the node says is recorded: a recording opened in Foxglove shows the
        # Diagnostics panel and the events too
        topics += [Topic(self._other[e.topic], e.type, e.qos) for e in EMITTED]
        # written by a process of its own, fed ~70 samples at a time (bag/recorder.py)
        self.writer = self.record = Recorder(
            path, topics, custom_data=rec.custom_data, chunk_period_s=LIVE_CHUNK_S,
            compression=rec.compression, max_file_bytes=rec.max_bytes,
            max_file_duration_s=rec.max_duration_s)
        self._out_ids = self.record.ids(list(self._names.values()))  # OUTPUT_TOPICS order
        self._in_id = self.record.ids([rec.input_topic])
        self._min_free = rec.min_free_bytes
        self.check_recording(force=True)

    def close(self, publish: Publish, custom_data: dict[str, str] | None = None) -> Path | None:
        """Step what is pending, then finalise the recording (with ``custom_data`` added);
        the recording's folder, if any."""
        self.count("no_clock", len(self.unclocked))  # the clock never came: no time for them
        self.unclocked = []
        self.drain(publish)
        self.detect()  # the last rows' order tracks recorded (events: none published now)
        self.monitor.estimator.finish()
        if self.writer is None:
            return None
        if self.record is not None:
            self.record.flush()
            self.writer.custom_data.update(custom_data or {})
            self.writer.close()
            self.record = None
        return self.writer.dir

    @property
    def input_counts(self) -> dict[str, int]:
        """The estimator gate's counts and the session's skips, by name (and the hub input's,
        where one arrived)."""
        counts = {**self.monitor.estimator.counts.as_dict(), **self.skipped}
        res = self.monitor.estimator.residuals
        if res.seen or any(self.hub_skipped.values()):
            counts.update({f"hub_{k}": v for k, v in self.hub_skipped.items()})
            counts.update(hub_residuals=res.count, hub_no_residual=res.late)
        return counts


def _general(raw: bytes, joint: str) -> tuple[int, int, float]:
    """A JointState of another layout through rosbags: (status, stamp ns, speed) with the
    status codes of ``decode_joint_velocity`` (3: undecodable)."""
    try:
        msg = _typestore().deserialize_cdr(raw, JOINT_STATE)
    except Exception:
        return 3, 0, math.nan
    names = list(msg.name)
    if joint not in names:
        return 1, 0, math.nan
    j = names.index(joint)
    if len(msg.velocity) <= j:
        return 2, 0, math.nan
    stamp = int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)
    return 0, stamp, float(msg.velocity[j])


_STORE: list[Any] = []


def _typestore() -> Any:
    if not _STORE:
        from rosbags.typesys import Stores, get_typestore

        _STORE.append(get_typestore(Stores.ROS2_JAZZY))
    return _STORE[0]
