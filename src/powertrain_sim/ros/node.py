"""driveline_estimator: the live node. Wiring only; the logic is ``live.LiveSession``.

Subscribes ``flywheel/joint_states`` (or a Float64), steps the estimator, publishes the
topics of ``messages`` (CDR bytes from the shared encoder), ``/diagnostics`` and
``driveline/events``, and records input and outputs with ``bag.BagWriter``.
"""

from __future__ import annotations

import datetime as dt
import gc
import math
import threading
import time
from collections import deque
from pathlib import Path

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, qos_profile_sensor_data
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from ..bag import RELIABLE, SENSOR_DATA, BagWriter, Topic, WriteBatch
from ..bag.cdr import decode_joint_velocity
from ..estimator import GateConfig
from ..live import STALE, LiveSession, Thresholds
from ..messages import OUTPUT_TOPICS, encode_outputs
from ..offline import provenance
from ..params import DrivelineParams, load_params
from ..resources import config_path
from ..signals.inputs import RPM
from . import parameters as P
from .direct import DirectSubscription, spin_beside

NAME = "driveline_estimator"
# Start-up events are rare and wanted whole: reliable and latched (transient local, the last
# 10 kept), so that a subscriber that matches after the start-up, or asks with the same
# durability later, still gets them.
EVENTS_QOS = QoSProfile(depth=10, durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: samples behind the stamp -> publish p50/p99 in /diagnostics
LATENCY_WINDOW = 10_000
#: input messages held while simulated time has no /clock yet; beyond, counted as no_clock
MAX_UNCLOCKED = 1000
#: the recording closes a chunk this often (s): its flush runs in the input callback and
#: costs ~0.7 ms at 0.1 s of 1 kHz samples (~2 ms at the writer's default 0.5 s); a crash
#: loses at most that much
LIVE_CHUNK_S = 0.1


class DrivelineEstimator(Node):
    def __init__(self, **kwargs: object) -> None:
        super().__init__(NAME, **kwargs)
        for name, spec in P.SPECS.items():
            self.declare_parameter(name, spec.default, P.descriptor(name, spec))
        bad = [msg for n in P.SPECS if (msg := P.check(n, self.get_parameter(n).value))]
        if bad:
            raise ValueError(bad[0])
        g = self._p
        self.params = load_params(_resolve(g("config")))
        self.session = LiveSession(
            self.params, self._thresholds({}), model=g("model"), average=g("output_filter") == "mean",
            gate=GateConfig(max_speed=g("max_speed_rpm") * RPM, max_gap=g("max_gap_s")),
            event_window_s=g("event_window_s"))
        compile_kernels(self.params, g("model"), g("output_filter") == "mean")
        self.t0_ns: int | None = None  # model time counts from this whole second of the stamps
        # The input is served on the main thread (``direct``), timers, services and QoS
        # events by rclpy's executor on another: every callback holds this lock.
        self._lock = threading.RLock()
        self.skipped = dict.fromkeys(("wrong_joint", "empty_velocity", "undecodable", "wrong_type",
                                      "lost_in_dds", "no_clock", "late_ticks", "stale_ticks",
                                      "internal_errors"), 0)
        self.add_on_set_parameters_callback(self._on_set)
        # No QoS-event handlers on the publishers: each one is a waitable that rclpy's
        # executor rebuilds into its wait set at every wake-up (~0.5 ms each time here)
        quiet = PublisherEventCallbacks(use_default_callbacks=False)
        self.pubs = {name: self.create_publisher(typ_class(typ), name, 10, event_callbacks=quiet)
                     for name, typ in OUTPUT_TOPICS}
        self.diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10,
                                              event_callbacks=quiet)
        self.event_pub = self.create_publisher(DiagnosticStatus, "driveline/events", EVENTS_QOS,
                                               event_callbacks=quiet)
        # sensor-data QoS (best effort, volatile) with a deeper queue than its 5, so that a
        # burst (a chunk written to disk, a GC pause) does not drop samples on our side
        qos = QoSProfile(depth=1000)
        if g("input_qos") == "sensor_data":
            qos.reliability = qos_profile_sensor_data.reliability
            qos.durability = qos_profile_sensor_data.durability
        self.float_input = g("input_type") == "float64"
        self.input_topic = "flywheel/joint_states"
        events = SubscriptionEventCallbacks(
            incompatible_type=self._guarded(lambda _s: self._count("wrong_type", 1)),
            message_lost=self._guarded(lambda s: self._count("lost_in_dds", s.total_count_change)),
            use_default_callbacks=False)
        self.sub = DirectSubscription(self, Float64 if self.float_input else JointState,
                                      self.input_topic, self._guarded(self._on_input), qos,
                                      event_callbacks=events)
        self.writer = self._open_recording(g("record_dir"), qos)
        # a writer call costs the same for one sample as for many: gathered, ~70 per call
        self.record = None if self.writer is None else WriteBatch(self.writer)
        # Timers run on the steady clock: with use_sim_time a ROS-clock timer would follow
        # /clock (stop with the replay, jump with it); batching, HIL ticks and ~1 Hz
        # diagnostics are wall-clock duties. Stamps still come from the node's clock.
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(g("diagnostics_period_s"), self._guarded(self._on_diagnostics),
                          clock=steady)
        self.held: float | None = None
        self.last_input_wall = None
        self.pending: list[bytes] = []  # input messages received, not yet stepped
        self.pending_ns: list[int] = []  # their arrival times (node clock, ns)
        self.unclocked: list[bytes] = []  # received under use_sim_time before any /clock
        self.input_driven = g("mode") == "input-driven"
        # read per message: kept as attributes (get_parameter costs more than the decode)
        self.float_scale = RPM if g("input_units") == "rpm" else 1.0
        self.joint = g("flywheel_joint")
        self.batch_period = g("batch_period_s")
        if self.input_driven and self.batch_period > 0:
            self.create_timer(self.batch_period, self._guarded(self._drain), clock=steady)
        if not self.input_driven:
            self.period = 1.0 / g("rate_hz")
            self.last_tick = None
            self.create_timer(self.period, self._guarded(self._on_tick), clock=steady)
        self._warned: dict[str, float] = {}
        self.stamp_latency: deque[float] = deque(maxlen=LATENCY_WINDOW)  # s, the last published
        # rclpy's first log call costs tens of ms (then ~1.4 ms each): pay it here, not in
        # the middle of a stream
        self.get_logger().info(f"ready: {g('mode')}, input {self.sub.topic_name}, "
                               f"model {g('model')}")

    def _guarded(self, callback):
        """A callback that holds the node's lock, and logs and counts an unexpected error
        instead of ending the node."""

        def run(*args: object) -> None:
            with self._lock:
                try:
                    callback(*args)
                except Exception as exc:  # the node must outlive a bug met by one message
                    self.skipped["internal_errors"] += 1
                    self._warn("internal", f"internal error in {callback.__name__}: {exc!r}",
                               error=True)

        return run

    def _p(self, name: str) -> object:
        return self.get_parameter(name).value

    # --- input ------------------------------------------------------------------------------
    def _on_input(self, raw: bytes) -> None:
        self._receive(raw)
        if self.input_driven and self.batch_period == 0:
            # take what else is queued already, so that one step serves them all: single
            # samples while the node keeps up, larger batches when it has fallen behind
            while (more := self.sub.take()) is not None:
                self._receive(more)
            self._drain()

    def _receive(self, raw: bytes) -> None:
        now_ns = self.get_clock().now().nanoseconds
        if now_ns == 0:  # simulated time before the first /clock (served by the other thread)
            if len(self.unclocked) < MAX_UNCLOCKED:
                self.unclocked.append(raw)  # held: logged at the first /clock
            else:
                self._count("no_clock", 1)
            return
        if self.unclocked:
            self.pending += self.unclocked
            self.pending_ns += [now_ns] * len(self.unclocked)
            self.unclocked = []
        self.pending.append(raw)
        self.pending_ns.append(now_ns)
        self.last_input_wall = self._wall()

    def _drain(self) -> None:
        """Record, decode and step every pending input message, in arrival order."""
        if not self.pending:
            return
        raws, arrivals = self.pending, np.array(self.pending_ns, dtype=np.int64)
        self.pending, self.pending_ns = [], []
        if self.record is not None:
            self.record.add([self.writer_input] * len(raws), arrivals, raws)
        t, w = self._decode(raws, arrivals)
        if not self.input_driven:
            if w.size:
                self.held = float(w[-1])
            return
        self._step(t, w)

    def _decode(self, raws: list[bytes], arrivals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Stamps (s) and speeds (rad/s) of the usable messages; the others counted."""
        if self.float_input:
            ok = np.array([len(r) == 12 for r in raws])
            self._count("undecodable", int((~ok).sum()))
            w = np.frombuffer(b"".join(r[4:12] for r, k in zip(raws, ok, strict=True) if k), "<f8")
            return arrivals[ok] * 1e-9, w * self.float_scale
        joint = self.joint
        t, w, status = decode_joint_velocity(raws, joint)
        if len(raws) == 1 and status[0] == 0:  # the usual call: nothing to count
            return t, w
        self._count("wrong_joint", int((status == 1).sum()))
        self._count("empty_velocity", int((status == 2).sum()))
        for i in np.flatnonzero(status == 3):  # other layouts: the general decoder
            try:
                msg = deserialize_message(raws[i], JointState)
            except Exception:
                self._count("undecodable", 1)
                continue
            if joint not in msg.name:
                self._count("wrong_joint", 1)
            elif len(msg.velocity) <= list(msg.name).index(joint):
                self._count("empty_velocity", 1)
            else:
                t[i] = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
                w[i] = float(msg.velocity[list(msg.name).index(joint)])
                status[i] = 0
        keep = status == 0
        return t[keep], w[keep]

    def _count(self, reason: str, n: int) -> None:
        if n <= 0:
            return
        self.skipped[reason] += n
        self._warn(reason, f"flywheel input skipped: {reason} ({self.skipped[reason]} so far)")

    def _warn(self, key: str, text: str, every_s: float = 5.0, error: bool = False) -> None:
        """A throttled log line. Throttled here: rclpy's own throttle still costs ~1.4 ms a
        call (it inspects the caller's frame) even when it prints nothing."""
        now = self._wall()
        if now - self._warned.get(key, -math.inf) < every_s:
            return
        self._warned[key] = now
        if error:  # two call sites: rclpy refuses one site logging at two severities
            self.get_logger().error(text)
        else:
            self.get_logger().warning(text)

    # --- stepping and publishing ------------------------------------------------------------
    def _step(self, t: np.ndarray, w: np.ndarray) -> None:
        if t.size == 0:
            return
        if self.t0_ns is None:
            finite = t[np.isfinite(t)]
            if finite.size == 0:
                self.session.estimator.counts.nonfinite += t.size
                return
            self.t0_ns = math.floor(finite[0]) * 1_000_000_000
        block, events = self.session.push(t - self.t0_ns * 1e-9, w)
        if block.frames.shape[0]:
            msgs = encode_outputs(block.published, block.theta01_dot_pp, block.rattle_23,
                                  block.rattle_34, self.params, self.t0_ns)
            payloads = {name: msgs.messages(name) for name in self.pubs}
            for name, pub in self.pubs.items():
                # lazy publishing: a volatile topic without subscribers would drop the
                # message anyway, and each publish costs 5-40 us here (more right after idle)
                if pub.get_subscription_count():
                    for data in payloads[name]:
                        pub.publish(data)
            # input stamp -> publish, meaningful when the stamps are this machine's clock
            now_ns = self.get_clock().now().nanoseconds
            self.stamp_latency.extend(((now_ns - msgs.stamps_ns) * 1e-9).tolist())
            if self.record is not None:
                m = msgs.stamps_ns.size
                self.record.add([self.writer_names[n] for n in self.pubs for _ in range(m)],
                                np.tile(msgs.stamps_ns, len(self.pubs)),
                                [d for n in self.pubs for d in payloads[n]])
        for ev in events:
            self._publish_event(ev)

    def _on_tick(self) -> None:
        now = self._wall()
        if self.last_tick is not None and now - self.last_tick > 1.5 * self.period:
            self.skipped["late_ticks"] += 1
        self.last_tick = now
        if self.last_input_wall is None or now - self.last_input_wall > self._p("stale_after_s"):
            self.skipped["stale_ticks"] += 1
        self._drain()  # take the latest input as the held speed
        if self.held is not None:
            self._step(np.array([self.get_clock().now().nanoseconds * 1e-9]), np.array([self.held]))

    def _publish_event(self, ev: object) -> None:
        data = ev.to_json()  # type: ignore[attr-defined]
        st = DiagnosticStatus(level=DiagnosticStatus.OK, name=f"{self.get_name()}: start-up",
                              message="start-up event", hardware_id="driveline")
        st.values = [KeyValue(key=k, value=f"{v:.6g}") for k, v in data.items()]
        self.event_pub.publish(st)
        self.get_logger().info("start-up event: " + ", ".join(f"{k}={v:.4g}" for k, v in data.items()))

    def _on_diagnostics(self) -> None:
        self._check_input_type()
        s = self.session.status()
        st = DiagnosticStatus(level=bytes([s.level]),
                              name=f"{self.get_name()}: estimator", message=s.message,
                              hardware_id="driveline")
        extra = {f"skipped_{k}": str(v) for k, v in self.skipped.items()}
        if self.stamp_latency:
            p50, p99 = np.percentile(np.fromiter(self.stamp_latency, float), [50, 99]) * 1e3
            extra["stamp_to_publish_p50_ms"] = f"{p50:.3f}"
            extra["stamp_to_publish_p99_ms"] = f"{p99:.3f}"
        if self.writer is not None:
            self.record.flush()  # a slow stream reaches the open chunk at least this often
            extra["recording"] = str(self.writer.dir)
            extra["recording_dropped"] = str(self.writer.dropped)
            if self.writer.error:
                extra["recording_error"] = self.writer.error
        st.values = [KeyValue(key=k, value=v) for k, v in {**s.values, **extra}.items()]
        arr = DiagnosticArray(status=[st])
        arr.header.stamp = self.get_clock().now().to_msg()
        self.diag_pub.publish(arr)
        if s.level != STALE and s.level > 0:
            self._warn("status", s.message, every_s=10.0)

    def _check_input_type(self) -> None:
        want = "std_msgs/msg/Float64" if self.float_input else "sensor_msgs/msg/JointState"
        topic = self.sub.topic_name
        wrong = [i for i in self.get_publishers_info_by_topic(topic) if i.topic_type != want]
        if wrong:
            self.skipped["wrong_type"] = len(wrong)
            self._warn("wrong_type_publisher", f"{len(wrong)} publisher(s) on {topic} of type "
                       f"{wrong[0].topic_type}, expected {want}: ignored", 10.0, error=True)

    # --- parameters and recording -----------------------------------------------------------
    def _thresholds(self, changes: dict[str, float]) -> Thresholds:
        vals = {k: float(changes.get(k, self._p(k))) for k in P.THRESHOLDS}
        return Thresholds(**vals)

    def _on_set(self, params: list) -> SetParametersResult:
        with self._lock:
            return self._apply(params)

    def _apply(self, params: list) -> SetParametersResult:
        changes = {p.name: p.value for p in params}
        for name, value in changes.items():
            why = P.check(name, value)
            if why:
                return SetParametersResult(successful=False, reason=why)
        if any(k in P.THRESHOLDS for k in changes):
            try:
                self.session.thresholds = self._thresholds(changes)
            except ValueError as exc:
                return SetParametersResult(successful=False, reason=str(exc))
        self.joint = changes.get("flywheel_joint", self.joint)
        return SetParametersResult(successful=True)

    def _open_recording(self, folder: str, qos: QoSProfile) -> BagWriter | None:
        if not folder:
            return None
        stamp = dt.datetime.now(tz=dt.UTC).strftime("%Y%m%d_%H%M%S_%f")
        path = Path(folder) / f"driveline_{stamp}"
        in_type = "std_msgs/msg/Float64" if self.float_input else "sensor_msgs/msg/JointState"
        self.writer_input = self.resolve_topic_name(self.input_topic)
        best_effort = qos.reliability == qos_profile_sensor_data.reliability
        topics = [Topic(self.writer_input, in_type, SENSOR_DATA if best_effort else RELIABLE)]
        topics += [Topic(self.resolve_topic_name(n), t) for n, t in OUTPUT_TOPICS]
        self.writer_names = {n: self.resolve_topic_name(n) for n, _ in OUTPUT_TOPICS}
        custom = provenance(self.params, {"node": self.get_fully_qualified_name()})
        writer = BagWriter(path, topics, custom_data=custom, chunk_period_s=LIVE_CHUNK_S)
        self.get_logger().info(f"recording to {path}")
        return writer

    def _wall(self) -> float:
        return time.monotonic()

    def close(self) -> None:
        """Step what is pending, then finalise the recording (input counts included)."""
        self._count("no_clock", len(self.unclocked))  # /clock never came: no time for them
        self._drain()
        if self.writer is not None:
            self.record.flush()
            self.writer.custom_data.update(provenance(self.params, {
                "input_counts": {**self.session.estimator.counts.as_dict(), **self.skipped}}))
            self.writer.close()
            if self.context.ok():
                self.get_logger().info(f"recording closed: {self.writer.dir}")
            else:  # after Ctrl-C rclpy's context is gone, and with it /rosout
                print(f"[INFO] [{NAME}]: recording closed: {self.writer.dir}", flush=True)


def _resolve(path: str) -> Path:
    """A relative config path: against the working directory, else the package's bundled
    config (``config/truck_4dof.yaml`` or ``truck_4dof.yaml`` alike, as in a checkout)."""
    p = Path(path)
    if p.is_absolute() or p.exists():
        return p
    bundled = config_path(p.name if p.parent == Path("config") else str(p))
    return bundled if bundled.exists() else p  # else the loader's error names the path given


def compile_kernels(params: DrivelineParams, model: str = "4dof", average: bool = True) -> None:
    """Compile (or load from the cache) every kernel of the stream before the first sample
    arrives, for the array layouts the stream uses: a block, then a single sample."""
    session = LiveSession(params, model=model, average=average)
    for t, w in (([0.0, 1e-3], [0.0, 1.0]), ([2e-3], [1.0])):
        block, _ = session.push(np.array(t), np.array(w))
        msgs = encode_outputs(block.published, block.theta01_dot_pp, block.rattle_23,
                              block.rattle_34, params)
        decode_joint_velocity(msgs.messages("driveline/clutch"), "clutch_damper")


def typ_class(type_name: str) -> type:
    return {"sensor_msgs/msg/JointState": JointState, "std_msgs/msg/Float64": Float64}[type_name]


def main(args: list[str] | None = None) -> int:
    """Entry point: ``powertrain-sim node [--ros-args ...]`` and ``ros2 run``."""
    from rclpy.executors import ExternalShutdownException

    try:
        rclpy.init(args=args)
    except Exception as exc:  # rclpy reports bad --ros-args as RCLError
        print(f"{NAME}: error: {str(exc).splitlines()[0]}")
        return 2
    node = None
    try:
        node = DrivelineEstimator()
        gc.collect()
        gc.freeze()  # start-up objects out of the collector's way: fewer long pauses later
        spin_beside(node, node.sub)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except ValueError as exc:
        print(f"{NAME}: error: {exc}")
        return 2
    finally:
        if node is not None:
            node.close()
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return 0
